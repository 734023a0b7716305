"""Views of episodes: rerun logging (`rerun`), the static figure (`figure`), its animation (`video`)
and the colours all three share (`palette`).  Each module imports its drawing library only when used."""
