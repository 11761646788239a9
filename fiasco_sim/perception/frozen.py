"""How the perception nets run: ``eager`` (PyTorch modules as built) or ``frozen`` (TorchScript).

``frozen`` traces a net once, freezes it (weights become constants, batch norms are folded
into the convolutions before them) and optimises it for inference (oneDNN convolutions on the
CPU): the same function of the same weights, computed in another order, so features agree with
``eager`` to float rounding (~1e-6 relative) but not bit for bit. On this project's two cores it
runs MobileNetV2 1.8x (one crop) to 3.6x (eight crops) faster than eager and, unlike eager,
gives every row the same result whatever batch it is in. ``camera.inference`` chooses it for
the camera source's backbone and grid detector (docs/experiments.md, "Speed of the detected
camera episode").
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Literal

from fiasco_sim.errors import FiascoError

if TYPE_CHECKING:
    import torch

Runtime = Literal["eager", "frozen"]
#: the ways a perception net can run
RUNTIMES: tuple[Runtime, ...] = ("eager", "frozen")


def check_runtime(runtime: object) -> Runtime:
    """``runtime`` if it is one of :data:`RUNTIMES`, else a one-line error."""
    if runtime not in RUNTIMES:
        raise FiascoError(f"unknown inference runtime {runtime!r}; choose one of: eager, frozen")
    return runtime


def freeze(module: torch.nn.Module, example: torch.Tensor) -> torch.jit.ScriptModule:
    """``module`` (in eval mode) traced on ``example``, frozen and optimised for inference.

    The trace holds no shape of ``example`` that the nets here depend on (convolutions, pools,
    nearest upsampling to a feature map's size), so other batch sizes run through it."""
    import torch

    module.eval()
    with warnings.catch_warnings(), torch.inference_mode(False), torch.no_grad():
        # TorchScript is deprecated in favour of torch.compile, which needs a C++ toolchain and
        # minutes of compiling on the CPU; the trace is still the fast path for a fixed net.
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        traced = torch.jit.trace(module, example, check_trace=False)
        return torch.jit.optimize_for_inference(torch.jit.freeze(traced))
