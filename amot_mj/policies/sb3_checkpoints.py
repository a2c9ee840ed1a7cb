"""SB3 training checkpoints (the zips of ``--resume``) loaded without unpickling anything:
`safe_sb3_load` checks the zip's members (at most `MAX_CHECKPOINT_BYTES` decompressed) and
replaces every pickled entry by objects built here."""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path

from amot_mj.errors import FileFormatError
from amot_mj.io import MAX_JSON_BYTES, first_line, parse_json
from amot_mj.policies.io import PolicyLoadError

__all__ = ["MAX_CHECKPOINT_BYTES", "safe_sb3_load"]


MAX_CHECKPOINT_BYTES = 2 ** 30  # an SB3 checkpoint's members, decompressed


def _sb3_data_keys(path: Path) -> dict:
    fix = "delete it to restart, or restore the previous copy"
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            total = sum(i.file_size for i in infos)
            if total > MAX_CHECKPOINT_BYTES or any(
                    i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
                    for i in infos):
                raise PolicyLoadError(f"checkpoint {path} claims {total} bytes decompressed "
                                      f"(at most {MAX_CHECKPOINT_BYTES}) or an unknown "
                                      f"compression; {fix}")
            if z.getinfo("data").file_size > MAX_JSON_BYTES:
                raise PolicyLoadError(f"checkpoint {path}: its data member is beyond "
                                      f"{MAX_JSON_BYTES} bytes; {fix}")
            data = parse_json(z.read("data").decode(), f"checkpoint {path} (data)", fix)
            for member in ("policy.pth",):
                z.read(member)  # checks the CRC: a truncated or damaged member fails here
        if not isinstance(data, dict):
            raise json.JSONDecodeError("not an object", "", 0)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, EOFError, OSError,
            UnicodeDecodeError, ValueError, NotImplementedError, zlib.error) as err:
        raise PolicyLoadError(f"checkpoint {path} is corrupt or truncated ({err}); {fix}") \
            from None
    for key, lo in (("num_timesteps", 0), ("n_envs", 1)):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= 10 ** 12:
            raise PolicyLoadError(f"checkpoint {path}: {key}={v!r:.80} must be an integer >= "
                                  f"{lo}; {fix}")
    return data


def safe_sb3_load(cls, path: Path, env, schedules: dict, objects: dict | None = None):
    """Load an SB3 checkpoint replacing every pickled entry with our own objects.

    Args:
        cls: The SB3 algorithm class (``PPO``, ``DQN``), whose ``MlpPolicy`` the checkpoint's
            policy class becomes.
        path: The checkpoint zip.
        env: The vectorised environment it resumes on; its spaces replace the saved ones and its
            ``num_envs`` must equal the saved ``n_envs``.
        schedules: {name: float} for the schedule entries (lr_schedule, clip_range, ...), each
            rebuilt as a constant schedule.
        objects: Other entries we rebuild (policy_kwargs), by name.

    Returns:
        The loaded model, on the CPU.

    Raises:
        PolicyLoadError: The zip is corrupt or too large, its ``n_envs`` differs from ``env``'s,
            or it holds a pickled entry we do not know how to rebuild.
    """
    from stable_baselines3.common.buffers import DictRolloutBuffer, ReplayBuffer, RolloutBuffer
    from stable_baselines3.common.utils import ConstantSchedule

    data = _sb3_data_keys(Path(path))
    if data["n_envs"] != getattr(env, "num_envs", data["n_envs"]):
        raise PolicyLoadError(f"checkpoint {path} was saved with n_envs={data['n_envs']}, this "
                              f"run has {env.num_envs}; resume with --n-envs {data['n_envs']}")
    replace = {
        "policy_class": cls.policy_aliases["MlpPolicy"],
        "observation_space": env.observation_space,
        "action_space": env.action_space,
        "_last_obs": None, "_last_original_obs": None, "_last_episode_starts": None,
        "ep_info_buffer": None, "ep_success_buffer": None,
        "rollout_buffer_class": RolloutBuffer, "replay_buffer_class": ReplayBuffer,
        "rollout_buffer_kwargs": {}, "replay_buffer_kwargs": {}, **(objects or {}),
    }
    del DictRolloutBuffer
    custom = {}
    for key, value in data.items():
        if isinstance(value, dict) and ":serialized:" in value:
            if key in replace:
                custom[key] = replace[key]
            elif key in schedules:
                custom[key] = ConstantSchedule(float(schedules[key]))
            else:
                raise PolicyLoadError(f"checkpoint {path} holds a pickled entry {key!r} that "
                                      "amot_mj will not unpickle")
    try:
        return cls.load(str(path), env=env, device="cpu", custom_objects=custom)
    except Exception as err:  # SB3 and torch raise many types for a damaged or foreign zip
        raise PolicyLoadError(f"checkpoint {path} cannot be loaded ({type(err).__name__}: "
                              f"{first_line(err)[:300]}); it is "
                              "damaged or was saved for other shapes - delete it to restart, or "
                              "restore the previous copy") from None
