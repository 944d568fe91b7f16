"""CUDA graph semantics on the CPU, for testing code written to be captured.

A CUDA graph records kernels with the addresses they read and write (capturing runs nothing); a
replay runs the same kernels on the same memory and runs no Python. ``EmulatedGraph`` records the aten
ops a capture runs (with the very tensors they were given; what they wrote is restored when the
capture ends) and a replay re-runs those ops only: an op's fresh result is written
into the tensor the capture produced, where the later recorded ops read it — as a graph's private
memory pool keeps intermediates at fixed addresses. So a step that reads a Python value which changes
between calls (a loop counter, a replaced tensor) replays stale, as it would on a GPU, and a host sync
during capture raises, as CUDA does.

``emulate_cuda_graphs(monkeypatch)`` stands it in for ``torch.cuda``'s stream and graph calls.
"""

from __future__ import annotations

import contextlib

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_flatten

_SYNCS = {torch.ops.aten._local_scalar_dense.default, torch.ops.aten.item.default}


class EmulatedGraph:
    def __init__(self):
        self.ops: list = []

    @torch.no_grad()  # a graph's kernels know no autograd
    def replay(self) -> None:
        for func, args, kwargs, outs in self.ops:
            fresh, _ = tree_flatten(func(*args, **kwargs))
            for old, new in zip(outs, fresh):
                if old is not None:
                    old.copy_(new)


class _Recorder(TorchDispatchMode):
    def __init__(self, graph: EmulatedGraph):
        super().__init__()
        self.graph = graph
        self.before: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}  # what the capture overwrote

    def _keep_what_is_written(self, func, args, kwargs) -> None:
        for i, arg in enumerate(func._schema.arguments):
            if arg.alias_info is None or not arg.alias_info.is_write:
                continue
            x = args[i] if i < len(args) else kwargs.get(arg.name)
            for t in tree_flatten(x)[0]:
                if isinstance(t, torch.Tensor) and id(t) not in self.before:
                    self.before[id(t)] = (t, t.clone())

    def restore(self) -> None:
        for t, value in self.before.values():
            t.copy_(value)

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func in _SYNCS:
            raise RuntimeError("operation not permitted when stream is capturing (a host sync)")
        self._keep_what_is_written(func, args, kwargs)
        result = func(*args, **kwargs)
        flat_in, _ = tree_flatten((args, kwargs))
        storages = {x.untyped_storage().data_ptr() for x in flat_in if isinstance(x, torch.Tensor)}
        outs = []
        for out in tree_flatten(result)[0]:
            # outputs that alias an input (views, in-place and out= ops) change when the op re-runs;
            # fresh results are copied into the capture's tensor
            fresh = isinstance(out, torch.Tensor) and out.untyped_storage().data_ptr() not in storages
            outs.append(out if fresh else None)
        self.graph.ops.append((func, args, kwargs, outs))
        return result


def emulate_cuda_graphs(monkeypatch) -> None:
    class Stream:
        def wait_stream(self, other):
            pass

    @contextlib.contextmanager
    def capture(graph: EmulatedGraph, **_):
        recorder = _Recorder(graph)
        with recorder:
            yield
        recorder.restore()

    monkeypatch.setattr(torch.cuda, "Stream", Stream)
    monkeypatch.setattr(torch.cuda, "current_stream", lambda: Stream())
    monkeypatch.setattr(torch.cuda, "stream", lambda s: contextlib.nullcontext())
    monkeypatch.setattr(torch.cuda, "CUDAGraph", EmulatedGraph)
    monkeypatch.setattr(torch.cuda, "graph", capture)
