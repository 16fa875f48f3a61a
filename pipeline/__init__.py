"""The drivers above the stages: the demo (``python -m pipeline.demo``), its staged, stamped
runs and its report. They run the stages as commands and read their outputs through ``foot``;
no stage imports this package."""
