"""mujoco-datagen's factory, in layers: ``pipeline`` (generation), ``store`` (the zarr format and the
learner feed; zarr + numpy only), ``tools`` (verify, render, export, video), ``viz`` (rerun), ``cli``.

Importing ``datagen`` does not import MuJoCo; it only sets the headless GL default that every
module below relies on, because MuJoCo reads ``MUJOCO_GL`` once, when it is first imported.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
