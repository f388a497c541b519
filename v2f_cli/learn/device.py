"""``--device``: where the networks run. The simulators always step on the CPU."""

from __future__ import annotations

from v2f_cli.errors import UserError


def resolve_device(choice: str) -> str:
    """``auto`` is CUDA when torch sees a CUDA device, else the CPU; ``cuda`` without one
    is a UserError that says so."""
    import torch

    if choice == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if choice == "cuda" and not torch.cuda.is_available():
        build = "a CPU-only build" if torch.version.cuda is None else f"CUDA {torch.version.cuda}"
        raise UserError(
            f"--device cuda: torch {torch.__version__} ({build}) sees no CUDA device; "
            "use --device cpu (or auto)"
        )
    if choice not in ("cpu", "cuda"):
        raise UserError(f"unknown device '{choice}' (auto, cpu or cuda)")
    return choice
