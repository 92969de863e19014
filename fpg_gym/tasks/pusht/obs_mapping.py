"""Which ``fpg/PushT-v0`` observation a checkpoint needs, and how to hand it over (numpy only, no torch, no pymunk).

``fpg-gym eval pusht`` runs any checkpoint that :func:`fpg_gym.policies.load_policy` reads. The policy says what it
needs through its adapter's ``obs_keys`` and ``obs_shapes`` (one env step, channels first for images);
:func:`pusht_obs_mapping` picks the env's ``obs_type`` that provides it and returns a :class:`PushTObsMapping`, the
function that turns the env's observation into the policy's (``FPGPolicyWrapper``'s ``obs_adapter``). The names follow
the two conventions a PushT checkpoint comes with:

* **LeRobot** (``lerobot.envs.utils.preprocess_observation``): ``pixels`` -> ``observation.image``, ``agent_pos`` ->
  ``observation.state``, ``environment_state`` -> ``observation.environment_state``;
* **Diffusion Policy**: ``pixels`` -> ``image``, ``agent_pos`` -> ``agent_pos`` (``PushTImageEnv``); a single low-dim
  key (``obs``) gets the bare 20-d ``keypoints`` observation (``PushTKeypointsEnv``), or the 5-d ``state`` when that
  is its size. Native fpg-gym policies name their key after the obs_type (``builtin:pusht``: ``keypoints``).

Images go from the env's ``uint8`` ``(H, W, 3)`` to ``float32`` ``(3, H, W)`` in ``[0, 1]`` (``/ 255``), what both
libraries feed their networks; nothing else is converted. Normalisation (LeRobot's preprocessor statistics, DP's
``LinearNormalizer``) and the eval-time crop stay inside the policy adapters, which is where the loaders put them, so
nothing is done twice. The env renders its pixel observations at the policy's image size (``observation_height``,
``observation_width``; 96 x 96 for every published PushT checkpoint). Keys the mapping does not produce, or shapes
that differ from the policy's, make the obs_type unfit, and :func:`pusht_obs_mapping` says why in one line.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpg_gym.tasks.pusht.settings import PUSHT_OBS_TYPE_CHOICES, PUSHT_OBS_TYPES

__all__ = ["OBS_TYPE_CHOICES", "PUSHT_OBS_TYPES", "ObsField", "PushTObsMapping", "pusht_obs_mapping"]

#: what ``obs_type`` accepts: ``"auto"`` or one of the env's obs types (:data:`PUSHT_OBS_TYPES`)
OBS_TYPE_CHOICES: tuple[str, ...] = PUSHT_OBS_TYPE_CHOICES

#: policy keys fed from each part of a dict observation (LeRobot's name, Diffusion Policy's name)
AGENT_POS_KEYS = ("observation.state", "agent_pos")
ENV_STATE_KEYS = ("observation.environment_state", "environment_state")
IMAGE_KEYS = ("observation.image", "image", "pixels")
#: the parts of each obs type: part -> shape of one step (``"obs"``: the bare array); pixels are ``(H, W, 3)``
_LOWDIM_SIZES = {"state": 5, "keypoints": 20}
_DEFAULT_SIZE = (96, 96)  # the env's default observation_height, observation_width


def _parts(obs_type: str, size: tuple[int, int]) -> dict[str, tuple[int, ...]]:
    pixels = (size[0], size[1], 3)
    return {
        "state": {"obs": (5,)},
        "keypoints": {"obs": (20,)},
        "environment_state_agent_pos": {"environment_state": (16,), "agent_pos": (2,)},
        "pixels": {"obs": pixels},
        "pixels_agent_pos": {"pixels": pixels, "agent_pos": (2,)},
    }[obs_type]


@dataclass(frozen=True)
class ObsField:
    """One policy input: ``policy_key`` <- the env observation's ``env_key`` (None: the bare array)."""

    policy_key: str
    env_key: str | None
    image: bool = False  # uint8 (..., H, W, 3) -> float32 (..., 3, H, W) / 255

    def describe(self) -> str:
        source = self.env_key or "observation"
        return f"{source} (uint8 HWC -> float32 CHW / 255)" if self.image else source


@dataclass(frozen=True)
class PushTObsMapping:
    """The env's ``obs_type`` for a policy and the mapping env observation -> policy observation.

    Callable on one observation or a batch (leading ``n_envs``), as ``FPGPolicyWrapper``'s ``obs_adapter``;
    picklable, so it travels with the agent to worker processes and Ray tasks. ``unused`` lists the parts of the
    observation the policy does not read.
    """

    obs_type: str
    fields: tuple[ObsField, ...]
    observation_size: tuple[int, int] | None = None  # (height, width) of pixel observations
    unused: tuple[str, ...] = ()

    def __call__(self, obs: Any) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for f in self.fields:
            if f.env_key is None:
                value = np.asarray(obs)
            else:
                if not isinstance(obs, Mapping) or f.env_key not in obs:
                    got = sorted(obs) if isinstance(obs, Mapping) else type(obs).__name__
                    raise ValueError(f"PushT observation lacks {f.env_key!r} (obs_type {self.obs_type!r}); got {got}")
                value = np.asarray(obs[f.env_key])
            if f.image:
                if value.ndim < 3 or value.shape[-1] != 3:
                    raise ValueError(f"{f.policy_key!r}: expected (..., H, W, 3) pixels, got shape {value.shape}")
                value = np.moveaxis(value, -1, -3).astype(np.float32) / np.float32(255.0)
            out[f.policy_key] = value
        return out

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """``gym.make`` keyword arguments of ``fpg/PushT-v0`` for this mapping."""
        kwargs: dict[str, Any] = {"obs_type": self.obs_type}
        if self.observation_size is not None:
            kwargs.update(observation_height=self.observation_size[0], observation_width=self.observation_size[1])
        return kwargs

    def describe(self) -> dict[str, Any]:
        """What the eval JSON's ``protocol`` records: the obs_type and, per policy key, where it comes from."""
        out: dict[str, Any] = {"obs_type": self.obs_type, "obs_mapping": {f.policy_key: f.describe()
                                                                          for f in self.fields}}
        if self.observation_size is not None:
            out["observation_size"] = list(self.observation_size)
        if self.unused:
            out["obs_unused"] = list(self.unused)
        return out


def _fit(obs_type: str, keys: Sequence[str], shapes: Mapping[str, tuple[int, ...]],
         size: tuple[int, int]) -> tuple[PushTObsMapping | None, str]:
    """The mapping of ``obs_type`` for the policy, or None and why not."""
    parts = _parts(obs_type, size)
    fields: list[ObsField] = []
    for key in keys:
        shape = tuple(shapes[key])
        if key in AGENT_POS_KEYS:
            part, want, image = "agent_pos", parts.get("agent_pos"), False
        elif key in ENV_STATE_KEYS:
            part, want, image = "environment_state", parts.get("environment_state"), False
        elif key in IMAGE_KEYS:
            part = "obs" if obs_type == "pixels" else "pixels"
            pix = parts.get(part)
            want = None if pix is None else (pix[2], pix[0], pix[1])  # the policy's view: channels first
            image = True
        elif len(keys) == 1 and len(shape) == 1:  # one low-dim key (DP's "obs", native "keypoints"): the bare array
            part, want, image = "obs", parts["obs"] if obs_type in _LOWDIM_SIZES else None, False
        else:
            return None, f"nothing feeds {key!r}"
        label = {"obs": obs_type if want is not None else "low-dim array"}.get(part, part)
        if want is None:
            return None, f"no {label} for {key!r}"
        if shape != want:
            return None, f"{key!r} expects shape {shape}, {label} gives {want}"
        fields.append(ObsField(key, None if part == "obs" else part, image))
    used = {f.env_key or "obs" for f in fields}
    unused = tuple(p for p in parts if p not in used)
    has_pixels = any(f.image for f in fields) or "pixels" in parts or obs_type == "pixels"
    return PushTObsMapping(obs_type, tuple(fields), size if has_pixels else None, unused), ""


def pusht_obs_mapping(obs_keys: Sequence[str], obs_shapes: Mapping[str, Sequence[int]],
                      obs_type: str = "auto") -> PushTObsMapping:
    """The :class:`PushTObsMapping` that feeds a policy with ``obs_keys`` / ``obs_shapes`` on ``fpg/PushT-v0``.

    ``obs_type="auto"`` picks the obs type whose every part the policy reads (else the first, in
    :data:`PUSHT_OBS_TYPES` order, that provides all it needs); a named obs type is checked. The image size of the
    env follows the policy's ``(3, H, W)`` images. Raises ``ValueError``, one line, naming what the policy needs and
    why each obs type does not fit (a key no part feeds; the key, the expected and the given shape).
    """
    if obs_type not in OBS_TYPE_CHOICES:
        raise ValueError(f"obs_type must be one of {list(OBS_TYPE_CHOICES)}, got {obs_type!r}")
    keys = tuple(obs_keys)
    if not keys:
        raise ValueError("the policy declares no observation keys")
    missing = [k for k in keys if k not in obs_shapes]
    if missing:
        raise ValueError(f"the policy declares no shapes for its observation keys {missing}")
    shapes = {k: tuple(int(d) for d in obs_shapes[k]) for k in keys}
    images = [shapes[k] for k in keys if k in IMAGE_KEYS and len(shapes[k]) == 3]
    size = (images[0][1], images[0][2]) if images else _DEFAULT_SIZE
    candidates = PUSHT_OBS_TYPES if obs_type == "auto" else (obs_type,)
    fits: list[PushTObsMapping] = []
    reasons: dict[str, list[str]] = {}  # why -> the obs types it rules out
    for name in candidates:
        mapping, why = _fit(name, keys, shapes, size)
        if mapping is None:
            reasons.setdefault(why, []).append(name)
        else:
            fits.append(mapping)
    if not fits:
        needs = ", ".join(f"{k!r}: {shapes[k]}" for k in keys)
        what = "no fpg/PushT-v0 obs_type fits" if obs_type == "auto" else f"obs_type {obs_type!r} does not fit"
        why = "; ".join(f"{', '.join(names)}: {text}" for text, names in reasons.items())
        raise ValueError(f"{what} the policy, which needs {{{needs}}} ({why}); obs types: {list(PUSHT_OBS_TYPES)}, "
                         f"fed by name as LeRobot does ({AGENT_POS_KEYS[0]!r} <- agent_pos, {ENV_STATE_KEYS[0]!r} "
                         f"<- environment_state, {IMAGE_KEYS[0]!r} <- pixels) or Diffusion Policy does ('agent_pos', "
                         f"'image', one low-dim key <- keypoints (20,) or state (5,))")
    complete = [m for m in fits if not m.unused]
    return (complete or fits)[0]
