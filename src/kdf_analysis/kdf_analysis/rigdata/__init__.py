"""Test-bench recordings into bags: ASAM MDF4, NI TDMS and CSV files read into channels with
their time bases (``channels``, ``mdf``, ``tdms``, ``csvfile``), the map file that names their
topics (``mapping``, ``plan``), fixed-layout messages serialised in bulk (``messages``) and the
MCAP writer that writes them a chunk at a time (``mcapbulk``, ``convert``)."""
