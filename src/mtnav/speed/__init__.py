"""Everything that makes training fast, behind one seam (:class:`~mtnav.speed.path.SpeedPath`).

The batched trainer calls the seam and nothing else of it. The thinkings never see it: an encoder reads the image
through a reader that says how (a pointwise linear map, or the spatial mean: :mod:`mtnav.thinking.cells`), a fact
of the model from which the cell tape derives what to gather; the LSTM lets an attached tape run its steps.
``speed=plain`` trains through the same calls without any of it.

- :mod:`~mtnav.speed.path`: the seam;
- :mod:`~mtnav.speed.compile`: the policy step, eager or ``torch.compile``-d;
- :mod:`~mtnav.speed.hardware`: bf16 where it is fast, the torch threads;
- :mod:`~mtnav.speed.lstm_tape`: the LSTM's deferred weight gradients;
- :mod:`~mtnav.speed.cell_tape`: the maps as cells of a table.
"""

from mtnav.speed.path import SpeedPath, wants_cells

__all__ = ["SpeedPath", "wants_cells"]
