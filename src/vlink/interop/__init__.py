"""vlink's virtual link inside other differential-IK libraries.

- :mod:`vlink.interop.pink`: a line-of-sight barrier, a field-of-view barrier and a
  target-tracking task for Pink (``pip install pin-pink``);
- :mod:`vlink.interop.mink`: the same for mink on MuJoCo (``pip install mink``), with
  :mod:`vlink.interop.mujoco_model` to build a MuJoCo model of a vlink robot.

Nothing is imported here: ``import vlink.interop.pink`` imports Pink, and only then
(``import vlink`` never imports Pink, mink or MuJoCo).
"""
