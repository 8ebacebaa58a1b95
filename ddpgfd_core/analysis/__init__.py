"""Reading finished runs: ``statistics`` holds every statistic the project reports (on ``scipy.stats``; the tables,
the benchmarks and the book all call it); ``results`` aggregates a sweep's run folders into summary.json, curves
and the paper's tables; ``tables`` writes the table files (markdown, CSV, captions); ``ablations`` the
one-switch-off tables; ``wallclock`` the time-to-a-success-rate rows. Reads run folders through ``run.runs`` and
imports nothing of the book."""
