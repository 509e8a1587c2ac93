"""The accelerators a Lightning Trainer is offered here, the check that this machine has one,
the hardware one training runs on (:class:`Hardware`) and torch's thread count for one piece of
work (:func:`torch_threads`)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from timid.errors import TimidError

ACCELERATORS = ("cpu", "gpu", "auto")


def check_accelerator(accelerator: str) -> str:
    """``accelerator`` if this machine has it; ``gpu`` without CUDA is a one-line error."""
    if accelerator not in ACCELERATORS:
        raise TimidError(f"unknown accelerator {accelerator!r} (choose from: "
                         f"{', '.join(ACCELERATORS)})")
    if accelerator == "gpu":
        import torch

        if not torch.cuda.is_available():
            raise TimidError("--accelerator gpu: no GPU is available here (torch sees no CUDA "
                             "device); use --accelerator cpu or auto")
    return accelerator


@dataclass(frozen=True)
class Hardware:
    """Where a training runs, as Lightning's Trainer takes it: ``accelerator`` (one of
    :data:`ACCELERATORS`), ``devices`` (processes on a CPU, or GPUs, of each machine),
    ``num_nodes`` (machines, each running the same command with ``MASTER_ADDR``,
    ``MASTER_PORT`` and ``NODE_RANK`` set, or under SLURM or torchrun) and ``strategy``;
    more than one process in all runs DDP."""

    accelerator: str = "cpu"
    devices: int = 1
    strategy: str = "auto"
    num_nodes: int = 1

    @property
    def processes(self) -> int:
        """The training's processes over every machine (DDP's world size)."""
        return self.devices * self.num_nodes

    def checked(self) -> Hardware:
        """Itself, once :func:`check_accelerator` has found this machine has the accelerator."""
        check_accelerator(self.accelerator)
        return self

    def trainer_arguments(self) -> dict[str, Any]:
        return {"accelerator": self.accelerator, "devices": self.devices, "strategy": self.strategy,
                "num_nodes": self.num_nodes}


CPU = Hardware()  # one CPU process, the default


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """torch computes on ``threads`` threads inside the block, and on the caller's count after."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
