"""``armik mirror --remote ENDPOINT``: the mirror on an arm served by ``armik serve``.

The served arm's joints (from its ``info``) are matched to the model's by name; the model is the
one named on the command line, or the server's if it is a shipped model (a name from the network
is never opened as a file). The link is :class:`armik.net.client.RemoteLink`, the same
:class:`armik.control.io.ArmLink` the viewer and the headless loop use for a local port.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable

import numpy as np

from armik.errors import ConfigError


def served_model(remote, model_arg: str | None):  # type: ignore[no-untyped-def]
    """The model to pose against a served arm: ``model_arg``, else the server's model if it is
    a shipped one (a name from the network is never opened as a path); and each served joint's
    q index in it (UnknownNameError naming the model's joints)."""
    import armik
    from armik.errors import UnknownNameError

    served = str(remote.info.get("model", ""))
    if model_arg is None and served not in armik.builtin_names():
        raise ConfigError(f"the served arm drives model {served[:60]!r}, which is not a shipped "
                          "model here", field="model", hint="pass the model file as MODEL")
    model = armik.load_model(model_arg or served)
    movable = [j.name for j in model.joints if j.kind.nq == 1]
    q_index = []
    for name in remote.joints:
        if name not in movable:
            raise UnknownNameError("joint", name[:60], movable, context=f"model '{model.name}'",
                                   hint="the served arm's joints must be joints of the model")
        q_index.append(model.joint_slice(name).start)
    return model, q_index


def _remote(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from armik.net.client import RemoteArm

    for opt in ("hardware", "port"):
        if getattr(args, opt, None):
            raise ConfigError(f"--{opt} is the server's when --remote is given",
                              hint="drop --" + opt)
    return RemoteArm(args.remote, name=args.remote_name, config=args.remote_config)


def mirror_remote(args: argparse.Namespace, *, headless: Callable[..., int],
                  view: Callable[..., None], preload: Callable[[], None]) -> int:
    """``armik mirror --remote ENDPOINT``: the viewer (or ``--no-view``) on a served arm; torque
    goes off when it leaves unless ``--hold`` (and the server's watchdog does it if this
    process dies). ``headless``, ``view`` and ``preload`` are the local mirror's (passed in:
    armik.cli.hardware calls this, so it cannot be imported from here)."""
    from armik.net.client import RemoteLink

    remote = _remote(args)
    with contextlib.ExitStack() as stack:
        remote.open()
        stack.callback(lambda: remote.close(torque_off=not args.hold))
        model, q_index = served_model(remote, args.model)
        link = RemoteLink(remote, q_index, model.dof)
        print(f"armik: connected to '{remote.name}' at {remote.endpoint}", file=sys.stderr,
              flush=True)
        if args.no_view:
            q = np.asarray(model.rest_pose(), dtype=np.float64)
            link.send(q)
            link.start()
            if not remote.leased:
                print(f"armik: {link.status().message}", file=sys.stderr, flush=True)
            return int(headless(args, model, None, link))
        preload()
        view(model, link, args.max_frames, start=link.start)
    return 0
