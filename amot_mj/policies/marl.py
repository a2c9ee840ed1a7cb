"""MAPPO and MADDPG policies behind the `Policy` interface (weights-only loading): `marl_policy`
loads a run's or a policy folder's MLP policy (`MARLPolicy`, one fixed layout) or the MAPPO
generalist (`amot_mj.policies.mappo_entity.EntityMAPPOPolicy`, any layout), as its
``policy.json`` describes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amot_mj.errors import FileFormatError, MissingFileError
from amot_mj.io import load_weights, read_json
from amot_mj.policies.base import Policy, stack_observations
from amot_mj.policies.io import PolicyLoadError
from amot_mj.policies.limits import NETWORK_SIZES  # the sizes MAPPO trains with: one source
from amot_mj.text import plural

SHAPE_FIELDS = ("n_cameras", "n_targets", "fovx_deg", "fovy_deg", "max_range", "range_metric",
                "step_deg", "arena_size", "camera_height", "pan_range_deg", "tilt_range_deg",
                "mounts")
# what the generalist's saved config must share with the env: the optics, not the layout
OPTICS_FIELDS = tuple(f for f in SHAPE_FIELDS if f not in ("n_cameras", "n_targets", "mounts"))
ENTITY_LIMITS = {k: NETWORK_SIZES[k][1] for k in ("blocks", "heads")}  # and hidden's MAX_WIDTH
# assets/policies/<this>/<name>/policy.pt|json: the shipped MAPPO generalists of each method
GENERALIST_FOLDERS = {"mappo": "mappo_generalist", "mappo_bc": "mappo_bc_generalist"}


def find_marl_generalist(method: str, cfg) -> Path | None:
    """The shipped MAPPO generalist of ``method`` whose optics are ``cfg``'s, if any: what
    `marl_policy` takes where no specialist was trained for the env's layout.

    Args:
        method: ``"mappo"`` or ``"mappo_bc"``.
        cfg: The env's config (any layout).

    Returns:
        Its folder (``assets/policies/<GENERALIST_FOLDERS[method]>/<name>/``, the first that
        fits in the order of `amot_mj.policies.shipped.generalist_folders`: a frozen sweep's
        before a development run's), or None where none is shipped or none fits.
    """
    from amot_mj.policies.shipped import generalist_folders

    mine = cfg.to_dict()
    for folder in generalist_folders(GENERALIST_FOLDERS[method]):
        try:
            meta = read_json(folder / "policy.json", "policy description", ("config",))
        except (FileFormatError, OSError):
            continue
        saved = meta.get("config")
        if (isinstance(meta.get("policy"), dict) and meta["policy"].get("class") == "entity"
                and isinstance(saved, dict)
                and all(saved.get(f) == mine.get(f) for f in OPTICS_FIELDS)):
            return folder
    return None


def _policy_stem(method: str, env, path) -> Path:
    """A shipped folder's ``policy``, else a run's best validation checkpoint ``best/policy``,
    else its last weights ``final/policy``; with no path, the policy shipped for these settings."""
    if path is None:
        from amot_mj.policies.shipped import find_shipped

        path = find_shipped(method, env.cfg)  # the shipped policy trained for these settings
    return _stem_in(method, Path(path), env.cfg.name)


def _stem_in(method: str, folder: Path, preset: str) -> Path:
    for stem in (folder / "policy", folder / "best" / "policy", folder / "final" / "policy"):
        if stem.with_suffix(".pt").is_file():
            return stem
    algo = "mappo" if method == "mappo_bc" else method
    extra = " --bc-steps 140000" if method == "mappo_bc" else ""
    hint = f"train one with scripts/train_marl.py --algo {algo} --preset {preset}{extra}"
    raise MissingFileError(f"no {method} policy (policy.pt, best/policy.pt or final/policy.pt) "
                            f"in {folder}; {hint}")


FIX = "restore it, or retrain with scripts/train_marl.py"


def _description(algo: str, stem: Path) -> dict:
    """The policy description ``<stem>.json`` of ``algo``, its sizes checked (`_check_shape`)."""
    meta = read_json(stem.with_suffix(".json"), f"{algo} policy description",
                     ("algo", "n_cameras", "n_targets", "hidden", "config"), FIX)
    if meta.get("algo") != algo:
        raise PolicyLoadError(f"{stem}.json holds a {meta.get('algo')!r} policy, not {algo!r}")
    _check_shape(stem, meta, FIX)  # before the weights are read or a network is built
    if "policy" in meta:
        _check_entity(stem, meta["policy"])
    return meta


def check_policy_folder(method: str, path, preset: str) -> None:
    """Check a MARL policy folder's description before any env is built or weights are read,
    so that a folder a trainer did not write is refused at once.

    Args:
        method: ``"mappo"``, ``"mappo_bc"`` or ``"maddpg"``.
        path: The policy or run folder given (``--path``).
        preset: The config's name, for the hint where no policy file is found.

    Raises:
        MissingFileError: No policy file in the folder.
        PolicyLoadError: The description is malformed, of another algorithm, or over the limits.
    """
    stem = _stem_in(method, Path(path), preset)
    try:
        _description("mappo" if method == "mappo_bc" else method, stem)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None


def marl_policy(env, algo: str, path=None) -> Policy:
    """The trained MAPPO or MADDPG policy of a folder, as its description says: the MAPPO
    generalist (``policy.class`` ``"entity"``) on any layout, else `MARLPolicy`.

    Args:
        env: The `MultiCameraEnv` it acts on.
        algo: ``"mappo"``, ``"mappo_bc"`` or ``"maddpg"``.
        path: A shipped policy folder or a run folder; None: the policy shipped for the env's
            settings.

    Returns:
        The policy: an `amot_mj.policies.mappo_entity.EntityMAPPOPolicy` or a `MARLPolicy`.

    Raises:
        MissingFileError: No policy file in the folder.
        PolicyLoadError: The description or weights are malformed, of another algorithm, or
            trained for other settings (the generalist: other optics).
    """
    if path is None and algo in GENERALIST_FOLDERS:
        stem = _stem_in(algo, _specialist_or_generalist(env, algo), env.cfg.name)
    else:
        stem = _policy_stem(algo, env, path)
    try:
        meta = _description("mappo" if algo == "mappo_bc" else algo, stem)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    if "policy" not in meta:
        return MARLPolicy(env, algo, path, stem)  # the file already found, not looked up again
    return _generalist(env, algo, path, stem, meta)


def marl_generalist(env, algo: str, path=None) -> Policy:
    """The MAPPO generalist of ``algo`` (method keys ``mappo_generalist`` and
    ``mappo_bc_generalist``): from ``path`` where given (a generalist's run or policy folder),
    else the one shipped for the env's optics; never a specialist, on any layout the presets
    included.

    Args:
        env: The `MultiCameraEnv` it acts on.
        algo: ``"mappo"`` or ``"mappo_bc"``.
        path: A generalist's run or policy folder; None: the shipped generalist.

    Returns:
        An `amot_mj.policies.mappo_entity.EntityMAPPOPolicy`.

    Raises:
        MissingFileError: No policy file in the folder.
        PolicyLoadError: The folder holds a specialist (one layout's MAPPO), or none is shipped
            for these optics, or the description or weights are malformed.
    """
    key = f"{algo}_generalist"
    if path is None:
        folder = find_marl_generalist(algo, env.cfg)
        if folder is None:
            raise PolicyLoadError(f"{key}: no {algo} generalist is shipped for these optics; "
                                  "train one with amot-mj train-marl --algo mappo --preset "
                                  f"train-layouts{' --bc-steps 70000' if algo == 'mappo_bc' else ''}"
                                  " and pass its run folder as path= (--path)")
        stem = _stem_in(algo, folder, env.cfg.name)
    else:
        stem = _stem_in(algo, Path(path), env.cfg.name)
    try:
        meta = _description("mappo", stem)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    if "policy" not in meta:
        raise PolicyLoadError(f"{key}: {stem}.json holds a MAPPO specialist (one layout's "
                              f"policy), not the layout-free generalist; use method {algo} for "
                              "it, or give a folder of amot-mj train-marl --algo mappo --preset "
                              "train-layouts")
    return _generalist(env, algo, path, stem, meta)


def _specialist_or_generalist(env, algo: str) -> Path:
    """The shipped MAPPO policy folder for ``env``: the specialist trained for its layout where
    one is, else the shipped generalist of ``algo``; PolicyLoadError naming both where neither
    is."""
    from amot_mj.policies.shipped import find_shipped

    if env.cfg.layout is None:
        try:
            return find_shipped(algo, env.cfg)
        except (PolicyLoadError, MissingFileError) as err:
            missing = str(err)
    else:
        missing = "a layout distribution needs the MAPPO generalist"
    folder = find_marl_generalist(algo, env.cfg)
    if folder is None:
        raise PolicyLoadError(f"{missing}; no {algo} generalist is shipped for these optics "
                              f"either (amot-mj train-marl --algo mappo --preset train-layouts"
                              f"{' --bc-steps 70000' if algo == 'mappo_bc' else ''} trains one "
                              "for any layout; pass its run folder as path= (--path))")
    return folder


def _generalist(env, algo: str, path, stem: Path, meta: dict) -> Policy:
    """The MAPPO generalist of a checked description ``meta``: its actor built from the sizes
    it records, the weights loaded into it, on any layout of the env's optics."""
    from amot_mj.policies.source import learned  # torch-free

    saved = meta["config"]
    if not isinstance(saved, dict):
        raise PolicyLoadError(f"{stem}.json: 'config' must be a JSON object; {FIX}")
    mine = env.cfg.to_dict()
    diff = {f: (saved.get(f), mine.get(f)) for f in OPTICS_FIELDS if saved.get(f) != mine.get(f)}
    if diff:
        raise PolicyLoadError(f"mappo generalist {stem} was trained with other optics (saved, "
                              f"environment): {diff}; evaluate it on an env of its optics (any "
                              "layout), or train one for these")
    try:
        weights = load_weights(stem.with_suffix(".pt"), "mappo policy weights", ("actor",), FIX)
    except FileFormatError as err:
        raise PolicyLoadError(str(err)) from None
    from amot_mj.policies.mappo_entity import EntityMAPPOActor, EntityMAPPOPolicy

    pol = meta["policy"]
    actor = EntityMAPPOActor(pol["hidden"], pol["blocks"], pol["heads"])
    try:
        actor.load_state_dict(weights["actor"])
    except (KeyError, RuntimeError, TypeError, AttributeError) as err:
        raise PolicyLoadError(f"{stem}.pt does not fit its own policy.json (an entity actor of "
                              f"hidden {pol['hidden']}, {plural(pol['blocks'], 'block')}, "
                              f"{plural(pol['heads'], 'head')}: {str(err)[:200]}); the file is "
                              "corrupt or mixed up - "
                              "retrain or restore it") from None
    source = learned(stem.with_suffix(".pt"), path)
    source["generalist"] = True  # one actor for any layout, not this layout's own
    source["text"] = "the MAPPO generalist (layout-free actor) " + source["text"].removeprefix(
        "the policy ")
    return EntityMAPPOPolicy(env, actor, algo, source)


class MARLPolicy(Policy):
    """Greedy (argmax) actions of a trained MAPPO shared actor or MADDPG per-camera actors.

    Args:
        env: The `MultiCameraEnv` it acts on; the policy's saved config must agree with its own
            in `SHAPE_FIELDS`.
        algo: ``"mappo"``, ``"mappo_bc"`` (MAPPO weights, cloned before PPO) or ``"maddpg"``;
            also the policy's ``name``.
        path: A shipped policy folder (``policy.pt``) or a run folder (``best/policy.pt``, else
            ``final/policy.pt``); None: the policy shipped for the env's settings.
        stem: The policy file's path without its suffix, where the caller has found it
            already (`marl_policy`); None: found from ``path``.

    Raises:
        MissingFileError: No policy file in the folder.
        PolicyLoadError: The description or weights are malformed, of another algorithm, or
            trained for other settings.
    """

    def __init__(self, env, algo: str, path=None, stem: Path | None = None):
        super().__init__(env)
        from amot_mj.policies.source import learned  # torch-free

        self.name = algo
        stem = _policy_stem(algo, env, path) if stem is None else stem  # resolved once
        self.source = learned(stem.with_suffix(".pt"), path)
        algo = "mappo" if algo == "mappo_bc" else algo  # MAPPO weights, cloned before PPO
        fix = FIX
        try:
            meta = _description(algo, stem)
            weights = load_weights(stem.with_suffix(".pt"), f"{algo} policy weights",
                                   ("actor",) if algo == "mappo" else ("actors",), fix)
        except FileFormatError as err:
            raise PolicyLoadError(str(err)) from None
        saved, mine = meta["config"], env.cfg.to_dict()
        if not isinstance(saved, dict):
            raise PolicyLoadError(f"{stem}.json: 'config' must be a JSON object; {fix}")
        diff = {f: (saved.get(f), mine.get(f)) for f in SHAPE_FIELDS if saved.get(f) != mine.get(f)}
        if diff:
            raise PolicyLoadError(f"{algo} policy {stem} was trained for other settings "
                                  f"(saved, environment): {diff}")
        n, m, h = meta["n_cameras"], meta["n_targets"], meta["hidden"]
        from amot_mj.policies.networks import BatchedActors, MADDPGPolicy, MAPPOActor, MAPPOPolicy

        try:
            if algo == "mappo":
                actor = MAPPOActor(n, m, h)
                actor.load_state_dict(weights["actor"])
                self.impl = MAPPOPolicy(actor, n, m)
            else:
                actors = BatchedActors(n, 3 * m, h)
                actors.load_state_dict(weights["actors"])
                self.impl = MADDPGPolicy(actors, n, m)
        except (KeyError, RuntimeError, TypeError, AttributeError) as err:
            raise PolicyLoadError(f"{stem}.pt does not fit its own policy.json ({err}); the file "
                                  "is corrupt or mixed up - retrain or restore it") from None

    def act_array(self, observations: dict) -> np.ndarray:
        """Greedy actions of the trained actor(s) on the stacked observations.

        Args:
            observations: {agent: (3m,) float32 observation}; every agent's is needed.

        Returns:
            (n,) int actions in 0..8, one per camera in agent order.
        """
        return self.impl.act(stack_observations(self.agents, observations, self.impl.m))


def _check_entity(stem, pol) -> None:
    """A description's ``policy`` entry: the generalist's class and sizes, within the limits,
    before anything is allocated for them."""
    from amot_mj.policies.io import MAX_WIDTH

    if not isinstance(pol, dict) or pol.get("class") != "entity":
        raise PolicyLoadError(f"{stem}.json: 'policy' must be {{'class': 'entity', 'hidden', "
                              f"'blocks', 'heads'}} (the MAPPO generalist), got {pol!r:.80}; {FIX}")
    sizes = {k: pol.get(k) for k in ("hidden", "blocks", "heads")}
    limits = {"hidden": MAX_WIDTH, **ENTITY_LIMITS}
    for key, value in sizes.items():
        if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= limits[key]):
            raise PolicyLoadError(f"{stem}.json: policy.{key} = {value!r:.40} must be an integer "
                                  f"in 1..{limits[key]}; the file is not one a trainer wrote - "
                                  f"{FIX}")
    if sizes["hidden"] % sizes["heads"]:
        raise PolicyLoadError(f"{stem}.json: policy.hidden {sizes['hidden']} is not a multiple "
                              f"of policy.heads {sizes['heads']}; {FIX}")


def _check_shape(stem, meta: dict, fix: str) -> None:
    """A MARL policy description's sizes, within the limits of every policy file (1-16 cameras
    and targets, 1-`MAX_WIDTH` hidden units), before anything is allocated for them."""
    from amot_mj.policies.io import MAX_WIDTH

    n, m, h = meta["n_cameras"], meta["n_targets"], meta["hidden"]
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in (n, m, h)):
        raise PolicyLoadError(f"{stem}.json: n_cameras, n_targets and hidden must be positive "
                              f"integers, got {(n, m, h)}; {fix}")
    for key, value, hi in (("n_cameras", n, 16), ("n_targets", m, 16), ("hidden", h, MAX_WIDTH)):
        if value > hi:
            raise PolicyLoadError(f"{stem}.json: {key} {value} is over the limit of {hi}; the "
                                  f"file is not one a trainer wrote - {fix}")
