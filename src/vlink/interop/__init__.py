"""vlink's virtual link inside other differential-IK libraries.

- :mod:`vlink.interop.pink`: a line-of-sight barrier, a field-of-view barrier and a
  target-tracking task for Pink (``pip install pin-pink``);
- :mod:`vlink.interop.mink`: the same for mink on MuJoCo (``pip install mink``), joined
  to the MuJoCo model by :class:`vlink.mujoco.joints.JointMap`
  (:func:`vlink.mujoco.build_mujoco_model` gives a model of a vlink robot);
- :mod:`vlink.interop.line_of_sight_rows`: the rows both compute (no Pink, no mink).

Nothing is imported here: ``import vlink.interop.pink`` imports Pink, and only then
(``import vlink`` never imports Pink, mink or MuJoCo; ``vlink.interop.mink`` imports
mink, MuJoCo and :mod:`vlink.mujoco`).
"""
