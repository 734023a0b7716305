"""Tables as text: the one renderer of the CLI's tables (`marjam.evaluation`) and the report's
(`marjam.analysis`).  It lays out cells already formatted; what a cell says (digits, units,
intervals) is its caller's."""

STYLES = ("text", "markdown")


def table(header, rows, style="text", indent=""):
    """`header` and `rows` (sequences of cells, each shown with ``str``) as one string, a line per
    row, ending in a newline.

    ``"text"``: aligned columns two spaces apart, the first left-aligned and the others
    right-aligned (numbers), the header above a rule of dashes, every line after `indent`.
    ``"markdown"``: a pipe table (``| a | b |`` under ``|---|---|``), cells unpadded."""
    cells = [[str(c) for c in row] for row in (header, *rows)]
    if style == "markdown":
        lines = ["| " + " | ".join(row) + " |" for row in cells]
        lines.insert(1, "|" + "|".join("---" for _ in header) + "|")
    elif style == "text":
        widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
        lines = [indent + "  ".join([row[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(row[1:], widths[1:])])
                 for row in cells]
        lines.insert(1, indent + "  ".join("-" * w for w in widths))
    else:
        raise ValueError(f"table style must be one of {', '.join(STYLES)}, got {style!r}")
    return "\n".join(lines) + "\n"
