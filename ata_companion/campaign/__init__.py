"""Monte-Carlo campaigns of lockstep runs (``ata-companion campaign``), one job per module.

- ``axes``: the sweep's grid from the command line (sizes, seeds, fault axes, noise);
- ``jobs``: one self-contained, picklable run and the function a worker calls on it;
- ``executors``: where the runs go (a local process pool or a Dask cluster), one interface;
- ``identity``: which code a process flies, so no worker mixes another version's runs in;
- ``native``: the mypyc-compiled copy of the same source (``--native``);
- ``store``: the resumable results file (one JSON line per finished run);
- ``stats``: Clopper-Pearson bounds for every rate;
- ``table``: the outcome table (Markdown and CSV);
- ``plots``: the report's figures;
- ``progress``: the progress line on stderr.

A composition package like ``demo``: it builds worlds (``sitl``) through the lockstep harness.
"""
