"""Register alignlab's gymnasium ids as soon as gymnasium is imported, without importing alignlab.

Gymnasium 0.26-0.29 loaded the ``gymnasium.envs`` entry-point group when it was imported, so
that ``gymnasium.make("alignlab/CarAlign-v0")`` worked in a fresh interpreter; gymnasium 1.x
dropped that loader.  alignlab therefore ships a one-line ``alignlab-gym-autoload.pth`` at the top
of ``site-packages`` (written by ``setup.py`` into the wheel and into the editable wheel), made by
:func:`pth_line` from this module's source.  At interpreter start-up site.py runs it:

1. start-up: :data:`_BOOT` defines a finder that only compares module names and puts it at the
   front of ``sys.meta_path``.  Nothing is imported (no gymnasium, mujoco, numpy or alignlab) and
   this module's source is not even compiled (~0.5 ms, against ~34 ms for the venv's start-up);
2. the first import of ``gymnasium.envs.registration`` (gymnasium imports it while it is itself
   being imported): the boot finder compiles this source (held as a string) and hands over to
   :class:`_Finder`, which lets the normal finders locate the module and wraps its loader
   (:class:`_Loader`): the module runs as usual, then :func:`register` adds the ids of
   :data:`ENTRY_POINTS` with *string* entry points (``"alignlab.envs.gym.env:CarAlignEnv"``), so
   that alignlab itself is imported only by ``gymnasium.make``.

Ids already in the registry are skipped (gymnasium warns on re-registration), and
:func:`alignlab.envs.gym.env.register_envs` (the declared ``gymnasium.envs`` entry point, for a
gymnasium that loads plugins again, and called when ``alignlab.envs.gym.env`` is imported) goes
through the same :func:`register`, so the two never disagree.

Every failure is swallowed: a half-uninstalled alignlab, a gymnasium without
``registry``/``register``, or any other surprise leaves Python start-up and the import of
gymnasium as they would be without the file.  The ``.pth`` holds a copy of this source taken at
install time: after editing this module, reinstall (``pip install -e .``).  ``python -S`` (no
site) does not run ``.pth`` files: there, import ``alignlab.envs.gym.env`` before ``make``.
"""

import sys

#: the ids and their (string) entry points; ``alignlab.envs.gym.env`` registers the same table
ENTRY_POINTS = {
    "alignlab/CarAlign-v0": "alignlab.envs.gym.env:CarAlignEnv",
    "alignlab/BoatAlign-v0": "alignlab.envs.gym.env:BoatAlignEnv",
    "alignlab/QuadAlign-v0": "alignlab.envs.gym.env:QuadAlignEnv",
}
#: ``spec.max_episode_steps`` of every id: the default budget (120 s) in default decision periods (1 s);
#: the environment itself ends the episode at its budget (``terminated``), this is the TimeLimit net
MAX_EPISODE_STEPS = 120
#: the module whose import triggers the registration
TARGET = "gymnasium.envs.registration"
#: the file name of the start-up hook in site-packages
PTH_NAME = "alignlab-gym-autoload.pth"
#: ``__name__`` under which the ``.pth`` executes this source
PTH_MODULE = "_alignlab_gym_autoload"


def register(registration) -> None:
    """Register :data:`ENTRY_POINTS` in gymnasium's ``registration`` module, skipping ids it has."""
    registry = registration.registry
    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in registry:
            try:
                registration.register(id=env_id, entry_point=entry_point, max_episode_steps=MAX_EPISODE_STEPS)
            except TypeError:            # a registry without max_episode_steps
                registration.register(id=env_id, entry_point=entry_point)


class _Loader:
    """Wraps the real loader of :data:`TARGET`: runs the module, then registers the ids."""

    def __init__(self, loader):
        self.loader = loader

    def __getattr__(self, name):
        return getattr(self.loader, name)

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        try:  # the module keeps its own loader (importlib.resources, reloading, introspection)
            module.__loader__ = self.loader
            module.__spec__.loader = self.loader
        except Exception:
            pass
        self.loader.exec_module(module)
        try:
            register(module)
        except Exception:
            pass


class _Finder:
    """A ``sys.meta_path`` finder that only reacts to :data:`TARGET`."""

    _alignlab_gym_autoload = True
    busy = False

    @classmethod
    def find_spec(cls, fullname, path=None, target=None):
        if fullname != TARGET or cls.busy:
            return None
        cls.busy = True
        try:
            for finder in sys.meta_path:
                if finder is cls or getattr(finder, "_alignlab_gym_autoload", False):
                    continue
                find = getattr(finder, "find_spec", None)
                spec = find(fullname, path, target) if find is not None else None
                if spec is not None:
                    if getattr(spec, "loader", None) is not None and hasattr(spec.loader, "exec_module"):
                        spec.loader = _Loader(spec.loader)
                    return spec
        except Exception:
            pass
        finally:
            cls.busy = False
        return None                  # the normal import machinery carries on (and says what is wrong)


#: the code the ``.pth`` runs at start-up, inside ``try``/``except Exception: pass`` so that nothing
#: it does can disturb start-up: a finder that only compares module names; on the first import of
#: :data:`TARGET` it compiles this module's source (kept as a string) and hands over to its
#: :class:`_Finder`.  Start-up pays for compiling these few lines only (well under 1 ms).
_BOOT = """\
try:
    import sys

    class _AlignlabGymAutoload:
        _alignlab_gym_autoload = True
        impl = None

        @classmethod
        def find_spec(cls, fullname, path=None, target=None):
            if fullname != {target!r}:
                return None
            try:
                if cls.impl is None:
                    g = {{'__name__': {name!r}}}
                    exec(compile({source!r}, {pth!r}, 'exec'), g)
                    cls.impl = g['_Finder']
                return cls.impl.find_spec(fullname, path, target)
            except Exception:
                return None

    if not any(getattr(f, '_alignlab_gym_autoload', False) for f in sys.meta_path):
        sys.meta_path.insert(0, _AlignlabGymAutoload)
except Exception:
    pass
"""


def pth_line(source: str) -> str:
    """The one line of the ``.pth`` file, with ``source`` (this module's text) embedded: site.py
    executes a ``.pth`` line that starts with ``import``; this one executes :data:`_BOOT`."""
    boot = _BOOT.format(target=TARGET, name=PTH_MODULE, source=source, pth=PTH_NAME)
    return f"import sys; exec({boot!r})\n"
