"""What a run is, written once: the methods (`methods`), the training settings with their flags,
grid keys and presets (`settings`), the grid point (`grid`) and the run folder (`folder`).

Torch-free, below `marjam.learning` and `marjam.torchrl`: the command line, the experiment grid,
both trainers, tuning and the report derive from it and restate none of it."""
