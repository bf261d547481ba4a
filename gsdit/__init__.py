"""gsdit: re-shoot a monocular video with new cameras through pseudo 4D Gaussian fields and GS-DiT.

Submodules are imported on demand (``import gsdit.render``); importing ``gsdit`` itself does no work.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
