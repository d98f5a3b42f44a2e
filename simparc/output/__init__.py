"""Writers of a ``Result``: files in an output folder, the Chrome trace, plots."""
