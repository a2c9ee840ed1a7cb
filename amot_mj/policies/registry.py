"""`make_policy(name, env, path=None)`: every method by name."""

from __future__ import annotations

from amot_mj.errors import UsageError, wrong_type
from amot_mj.policies.names import DIAGNOSTICS
from amot_mj.text import noun_for

METHODS = ("fixed", "greedy", "scripted", "oracle", "hrl", "hrl_generalist", "mappo", "mappo_bc",
           "mappo_generalist", "mappo_bc_generalist", "maddpg", *DIAGNOSTICS)
MARL_GENERALISTS = {"mappo_generalist": "mappo", "mappo_bc_generalist": "mappo_bc"}


def make_policy(name: str, env, path=None, **kwargs):
    """Build the policy ``name`` for a `MultiCameraEnv`.

    ``"fixed"`` (every camera holds its initial pose), ``"greedy"``, ``"scripted"`` (the
    best-angle pair rule with the midrange tracker) and ``"oracle"`` need no training.
    ``"hrl"`` takes the specialist trained for the env's layout where one is shipped, else the
    shipped generalist; ``"hrl_generalist"`` always takes the generalist (the layout-free
    coordinator, `amot_mj.policies.generalist`), on any layout the presets included.
    ``"mappo"`` and ``"mappo_bc"`` likewise take the specialist where one is shipped, else
    their generalist; ``"mappo_generalist"`` and ``"mappo_bc_generalist"`` always take the
    generalist (`amot_mj.policies.marl.marl_generalist`).
    ``"mappo_bc"`` is MAPPO pre-trained by behaviour cloning of ``"scripted"`` (a MAPPO policy
    file; shipped under its own name). The diagnostics ``"hrl-oracle-assign"``,
    ``"scripted-oracle-assign"``, ``"midrange-oracle-assign"`` and ``"scripted-pair-assign"``
    are in `amot_mj.policies.diagnostic`. The first call sets torch to one thread unless
    ``OMP_NUM_THREADS`` is set (`amot_mj.threads`): the networks are small, and more threads
    only oversubscribe the cores.

    Args:
        name: The method, one of `METHODS`.
        env: The `MultiCameraEnv` the policy acts on.
        path: Where a trained method loads from: a run folder or a policy folder (for
            ``"hrl-oracle-assign"``, an executors folder); None: the policy shipped for the
            env's preset. An untrained method takes no path.
        **kwargs: Options for the method's constructor (``"fixed"``, ``"greedy"`` and
            ``"oracle"`` take options; the others none).

    Returns:
        The policy, an `amot_mj.policies.Policy`: ``reset(seed)``, then ``act(obs)`` every
        step.

    Raises:
        UsageError: A name, env or path of the wrong type, an unknown method, a path for an
            untrained method, or an option the method does not take.
    """
    import os
    import sys

    from amot_mj import threads

    if not isinstance(name, str):
        raise wrong_type("make_policy", "name", name, f"a str (one of {', '.join(METHODS)})")
    envs = sys.modules.get("amot_mj.envs.multi_camera")  # not loaded: env cannot be one
    if envs is None or not isinstance(env, envs.MultiCameraEnv):
        raise wrong_type("make_policy", "env", env, "an amot_mj.MultiCameraEnv (every method "
                         "acts for the whole camera team)")
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise wrong_type("make_policy", "path", path, "a str or os.PathLike (a run or policy "
                         "folder)")
    if path is not None:
        _check_lookup(path)
    if kwargs and name in METHODS and name not in ("fixed", "greedy", "oracle"):
        raise UsageError(f"method {name!r} takes no {noun_for(len(kwargs), 'option')} "
                         f"{sorted(kwargs)}; its options: none")
    if name not in METHODS:
        raise UsageError(f"unknown method {name!r}; available: {sorted(METHODS)}")
    threads.for_small_networks()  # one torch thread unless the user chose (amot_mj.threads)
    if name == "hrl":
        from amot_mj.policies.generalist import EntityHierarchical, is_generalist
        from amot_mj.policies.hierarchical import Hierarchical

        if path is not None and is_generalist(path):  # the layout-free coordinator's folder
            return EntityHierarchical.load(env, path)
        if path is None:  # the specialist trained for this layout, else the shipped generalist
            return _specialist_or_generalist(env)

        return Hierarchical.load(env, path)
    if name == "hrl_generalist":
        return _generalist(env, path)
    if name in ("mappo", "maddpg", "mappo_bc"):
        from amot_mj.policies.marl import marl_policy

        return marl_policy(env, name, path)  # the MAPPO generalist where the folder holds it
    if name in MARL_GENERALISTS:
        from amot_mj.policies.marl import marl_generalist

        return marl_generalist(env, MARL_GENERALISTS[name], path)
    if name == "scripted":
        from amot_mj.policies.diagnostic import make_scripted

        return make_scripted(env, path)
    if name in DIAGNOSTICS:
        from amot_mj.policies.diagnostic import make_diagnostic

        return make_diagnostic(name, env, path)
    if path is not None:
        raise UsageError(f"method {name!r} needs no trained weights; drop path={path!r}")
    from amot_mj.policies.fixed import Fixed
    from amot_mj.policies.greedy import Greedy
    from amot_mj.policies.oracle import Oracle

    builders = {"fixed": Fixed, "greedy": Greedy, "oracle": Oracle}
    import inspect

    params = inspect.signature(builders[name]).parameters
    unknown = sorted(set(kwargs) - {k for k in params if k != "env"})
    if unknown:
        raise UsageError(f"method {name!r} takes no {noun_for(len(unknown), 'option')} "
                         f"{unknown}; its options: "
                         f"{[k for k in params if k != 'env'] or 'none'}")
    return builders[name](env, **kwargs)


def _check_lookup(path) -> None:
    """UsageError where ``path`` cannot even be looked up (a NUL in it, a name longer than the
    filesystem allows); a path that is simply missing is named by the method's loader."""
    import errno
    import os

    text = os.fsdecode(path)
    if "\0" in text:
        raise UsageError(f"make_policy: path {text[:80]!r} holds a NUL character, which no path "
                         "may; give a run or policy folder")
    try:
        os.stat(text)
    except OSError as err:
        if err.errno not in (errno.ENOENT, errno.ENOTDIR):
            raise UsageError(f"make_policy: path {text[:80]!r}{'...' if len(text) > 80 else ''} "
                             f"cannot be looked up ({err.strerror}); give a run or policy "
                             "folder") from None


def _generalist(env, path):
    """The generalist hierarchy: from ``path`` (an entity coordinator's folder), else the
    shipped one for the env's optics."""
    from amot_mj.policies.generalist import EntityHierarchical, is_generalist
    from amot_mj.policies.io import PolicyLoadError

    if path is not None:
        if not is_generalist(path):
            raise PolicyLoadError(f"hrl_generalist: {path} holds no layout-free coordinator (its "
                                  "coordinator.json or best/policy.json describes no entity "
                                  "policy); give a folder of amot-mj train-coordinator --policy "
                                  "entity, or use method hrl for a specialist")
        return EntityHierarchical.load(env, path)
    return _shipped_generalist(env, "hrl_generalist: no generalist is shipped for these optics")


def _shipped_generalist(env, missing: str):
    """The generalist shipped for ``env``'s optics; PolicyLoadError saying ``missing`` (and how
    to train one) where none is."""
    from amot_mj.policies.generalist import EntityHierarchical, find_generalist
    from amot_mj.policies.io import PolicyLoadError

    folder = find_generalist(env.cfg)
    if folder is None:
        raise PolicyLoadError(f"{missing}; train one with amot-mj train-coordinator --policy "
                              "entity and pass path= (--path)")
    return EntityHierarchical.load(env, folder, shipped=True)


def _specialist_or_generalist(env):
    """The shipped hierarchy for ``env``: the specialist trained for its layout where one is,
    else the shipped generalist (`amot_mj.policies.generalist.find_generalist`)."""
    from amot_mj.policies.generalist import EntityHierarchical, find_generalist
    from amot_mj.policies.hierarchical import Hierarchical
    from amot_mj.policies.io import PolicyLoadError
    from amot_mj.policies.shipped import find_shipped

    if env.cfg.layout is None:
        try:
            find_shipped("hrl", env.cfg)
        except PolicyLoadError as err:  # none trained for this layout
            folder = find_generalist(env.cfg)
            if folder is None:
                raise PolicyLoadError(f"{err}; no generalist is shipped for these optics either "
                                      "(amot-mj train-coordinator --policy entity trains one "
                                      "for any layout)") from None
            return EntityHierarchical.load(env, folder, shipped=True)
        return Hierarchical.load(env, None)
    return _shipped_generalist(env, "a layout distribution needs the generalist hierarchy, and "
                                    "none is shipped for these optics")
