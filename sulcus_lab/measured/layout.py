"""The layout of a processed folder: the names ``process`` writes into
``DIR/processed/`` and the sub-folder ``compare`` and ``fit-force`` own."""

from __future__ import annotations

#: The output folder of ``process`` inside an experiment folder.
PROCESSED_DIR = "processed"
#: Every stage's tree, NeXus-style (:mod:`sulcus_lab.io.nexus`).
RESULTS_NAME = "results.h5"
#: The per-cycle and per-record summary, with its format string.
SUMMARY_NAME = "summary.json"
SUMMARY_FORMAT = "sulcus-lab-summary/1"
#: Every line of the run, timestamped.
LOG_NAME = "log.txt"
#: Sub-folder of ``processed/`` owned by ``compare`` and ``fit-force``.
COMPARE_DIR = "compare"
#: What an unreadable ``results.h5`` was expected to be (for its error message).
EXPECTED = "processed/results.h5 written by `sulcus-lab process`"
