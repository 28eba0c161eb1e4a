"""Named observation groups of the gymnasium MuJoCo v5 tasks (default env kwargs).

A task's flat observation is the concatenation, in order, of the groups of
:data:`OBS_GROUPS` (name, length), as ``_get_obs`` of gymnasium's ``mujoco/*_v5.py`` builds
it with the default keyword arguments (current positions excluded, every optional part of
Ant's and Humanoid's observation included):

* Hopper-v5: ``qpos[1:]`` (5), ``clip(qvel, -10, 10)`` (6);
* Walker2d-v5 and HalfCheetah-v5: ``qpos[1:]`` (8), ``qvel`` (9; Walker2d clipped to ±10);
* Ant-v5: ``qpos[2:]`` (13), ``qvel`` (14), ``clip(cfrc_ext, -1, 1)[1:]`` (13 bodies x 6 = 78);
* Humanoid-v5: ``qpos[2:]`` (22), ``qvel`` (23), ``cinert[1:]`` (13 x 10 = 130),
  ``cvel[1:]`` (13 x 6 = 78), ``qfrc_actuator[6:]`` (17), ``cfrc_ext[1:]`` (13 x 6 = 78);
* Reacher-v5: ``cos(qpos[:2])`` (2), ``sin(qpos[:2])`` (2), the target's ``qpos[2:]`` (2),
  ``qvel[:2]`` (2), ``(fingertip - target)[:2]`` (2).

``TrainConfig.cost_obs_groups`` names the groups the WAIL ground cost and the reward net see
(:func:`continuous.rewards.cost_feature_columns`). ``tests/test_envs.py`` checks each layout
against the environment (group lengths sum to the observation size; a group's slice of the
observation equals the simulator data it is built from). This module imports numpy only.
"""

from __future__ import annotations

import numpy as np

#: Observation layout of each task with named groups: ordered (name, length) pairs.
OBS_GROUPS: dict[str, tuple[tuple[str, int], ...]] = {
    "Hopper-v5": (("qpos", 5), ("qvel", 6)),
    "Walker2d-v5": (("qpos", 8), ("qvel", 9)),
    "HalfCheetah-v5": (("qpos", 8), ("qvel", 9)),
    "Ant-v5": (("qpos", 13), ("qvel", 14), ("cfrc_ext", 78)),
    "Humanoid-v5": (("qpos", 22), ("qvel", 23), ("cinert", 130), ("cvel", 78),
                    ("qfrc_actuator", 17), ("cfrc_ext", 78)),
    "Reacher-v5": (("cos_qpos", 2), ("sin_qpos", 2), ("target_qpos", 2), ("qvel", 2),
                   ("fingertip_minus_target", 2)),
}


def obs_group_slices(env_id: str) -> dict[str, slice]:
    """Each group's slice of the observation vector, in observation order (``KeyError`` for a
    task without groups)."""
    out, start = {}, 0
    for name, n in OBS_GROUPS[env_id]:
        out[name] = slice(start, start + n)
        start += n
    return out


def parse_obs_groups(env_id: str, text: str, field: str = "cost_obs_groups"
                     ) -> tuple[str, ...]:
    """The group names of the comma-separated ``text`` (spaces around names ignored), in
    observation order. ``""`` gives ``()`` (the whole observation).

    Raises ``ValueError`` naming ``field``: a task without groups, an unknown or repeated
    group (with the task's known groups), or a non-empty text that names no group.
    """
    if not isinstance(text, str):
        raise ValueError(f"{field} must be a string, got {type(text).__name__}")
    if text == "":
        return ()
    if env_id not in OBS_GROUPS:
        raise ValueError(f"{field}: {env_id} has no named observation groups (tasks with "
                         f"groups: {', '.join(OBS_GROUPS)}); leave it empty for the whole "
                         "observation")
    known = [name for name, _ in OBS_GROUPS[env_id]]
    names = [s.strip() for s in text.split(",") if s.strip()]
    hint = f"{env_id}'s groups: {', '.join(known)}; the actions are always kept"
    if not names:
        raise ValueError(f"{field}: {text!r} selects no group ({hint})")
    for name in names:
        if name not in known:
            raise ValueError(f"{field}: unknown group {name!r} ({hint})")
        if names.count(name) > 1:
            raise ValueError(f"{field}: group {name!r} given twice ({hint})")
    return tuple(n for n in known if n in names)


def obs_group_columns(env_id: str, names) -> np.ndarray:
    """Sorted (int64) observation indices of the groups ``names`` of ``env_id``."""
    sl = obs_group_slices(env_id)
    cols = [np.arange(sl[n].start, sl[n].stop, dtype=np.int64) for n in names]
    return np.sort(np.concatenate(cols)) if cols else np.zeros(0, np.int64)
