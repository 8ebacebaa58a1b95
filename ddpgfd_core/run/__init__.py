"""Running the agent: building a run from a ``RunConfig`` (``build``: env, demos, buffer, agent), the demo
datasets (``demos``), the one visible training loop (``trainer``, with its resumable state in ``loop_state`` and
the entry points in ``train``), evaluation and exported policies (``evaluation``), checkpoints, the run folder and
its files (``runs``, the one module that names them; ``record``, the provenance beside every number), and grids
of runs (``grid``) run in parallel (``sweep``). Imports ``algo``, ``config``, ``presets`` and ``envs``; never the
analysis or the book."""
