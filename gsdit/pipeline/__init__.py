"""What the commands do, as library functions (no typer): the CLI in :mod:`gsdit.cli` only parses options
and prints.

- :mod:`~gsdit.pipeline.options`: the option groups (documented dataclasses) shared by render/track/generate.
- :mod:`~gsdit.pipeline.source`: ``load_source`` → :class:`~gsdit.io.clip.Clip`, ``with_depth``,
  ``with_poses``.
- :mod:`~gsdit.pipeline.trajectories`: ``build_trajectories``, ``subject_depth``.
- :mod:`~gsdit.pipeline.field`: ``build_field`` and edits.
- :mod:`~gsdit.pipeline.reshoot`: ``reshoot`` (a field along many cameras into an output folder).
- :mod:`~gsdit.pipeline.outputs`: output folders that never lose a user's file.
- :mod:`~gsdit.pipeline.render`, :mod:`~gsdit.pipeline.generate` (render → GS-DiT),
  :mod:`~gsdit.pipeline.track`: the commands' jobs.

Import the submodules you need; this package imports nothing heavy on its own.
"""
