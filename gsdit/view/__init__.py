"""``gsdit view``: the 4D field in a browser (viser), with keyframed camera design and a live preview.

- :mod:`~gsdit.view.sources`: what is viewed (an output folder of ``gsdit render``, a ``field.npz``, or a
  clip with depth) → :class:`~gsdit.view.sources.ViewSource`;
- :mod:`~gsdit.view.scene`: the point cloud at time t (at most :data:`~gsdit.view.scene.MAX_POINTS`
  points) and the camera paths in the viewer's world;
- :mod:`~gsdit.view.design`: keyframes → :class:`~gsdit.camera.Trajectory`;
- :mod:`~gsdit.view.writes`: saving paths and rendering them into the output folder (its manifest kept);
- :mod:`~gsdit.view.app`: :class:`~gsdit.view.app.ViewerApp`, the viser page and its Python API.

Import the submodules you need; this package imports nothing heavy on its own (viser only in ``app``).
"""
