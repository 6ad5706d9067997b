"""Campaign variants on a Ray cluster (``hylos sweep --ray [ADDRESS]``; extra ``hylos[ray]``).

Without an address a local Ray instance is started for the run (``num_cpus`` = the workers,
no dashboard) and stopped at the end; with one (``ray://host:10001`` or ``host:6379``, or
``auto``) the variants go to that cluster, which is left running. Each variant is one task
(one CPU) running :func:`hylos.campaign.worker.execute`; on a cluster the workers write into a
temporary folder and send the files back, so they need no access to the driver's disk, but
every node needs hylos (the same version) and its dependencies installed, and the files the
scenario names (a heightmap, a vehicle file) at the same path.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

from hylos.errors import CampaignError


def _import_ray():
    try:
        import ray
    except ImportError:
        raise CampaignError(
            "--ray needs Ray: pip install 'hylos[ray]' (or ray), or run without --ray on the "
            "local process pool"
        ) from None
    return ray


def run_on_ray(tasks: list[dict], address: str | None, workers: int) -> Iterator[dict]:
    """Run ``tasks`` as Ray tasks; yields answers as they finish (and running counts)."""
    if not tasks:
        return
    ray = _import_ray()
    from hylos.campaign.worker import execute

    started = False
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        try:
            if address is None:
                # a local cluster for this run; the workers inherit this environment
                env = {k: os.environ[k] for k in ("PYTHONPATH", "MUJOCO_GL") if k in os.environ}
                ray.init(num_cpus=workers, runtime_env={"env_vars": env}, **kwargs)
            else:
                ray.init(address=address, **kwargs)
        except Exception as exc:  # ConnectionError, RuntimeError, ValueError from Ray
            where = "a local Ray instance" if address is None else f"the Ray cluster {address!r}"
            text = " ".join(str(exc).split())[:300]
            raise CampaignError(f"--ray: cannot start or reach {where}: {text}") from None
        started = True
    remote = ray.remote(num_cpus=1, max_retries=0)(execute)
    pending: dict = {}
    try:
        pending.update({remote.remote(task): task["id"] for task in tasks})
        while pending:
            yield {"event": "running", "running": min(len(pending), workers)}
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                task_id = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # the task died (node lost, worker killed)
                    text = " ".join(str(exc).split())[:300]
                    yield {
                        "id": task_id,
                        "status": "failed",
                        "error": f"Ray task failed: {type(exc).__name__}: {text}",
                        "summary": {},
                    }
    except BaseException:
        for ref in list(pending):
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
