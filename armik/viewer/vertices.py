"""Per-frame geometry (lines, the shadow's quad, discs) drawn from a vertex buffer object.

The renderer's per-frame pieces were drawn in immediate mode (``glBegin`` / ``glEnd``), whose
vertices Mesa gathers in a buffer of its own and draws at the next state change. A
:class:`VertexStream` instead copies each batch into one buffer object of ours (orphaned on
every upload: ``glBufferData`` with no data, then ``glBufferSubData``, so a draw still in
flight keeps its old storage) and draws it with ``glDrawArrays``. Nothing is read from client
memory after the call returns, and no buffer or array is left bound or enabled: client-side
arrays drawn afterwards (imgui's, a display list being compiled) cannot read ours.

The arrays are the fixed-function ones (``gl_Vertex``, ``gl_Color``), so the same draw feeds
the lit and shadow programs and unlit fixed-function lines. Needs a current GL context; the
buffer is made on first use and belongs to that context (the renderer keeps one).
"""

from __future__ import annotations

import ctypes

import numpy as np
from OpenGL import GL


class VertexStream:
    """One streamed vertex buffer: :meth:`draw` uploads and draws a batch of vertices."""

    def __init__(self) -> None:
        self._buffer = 0
        self.uploads = 0  # batches drawn (for tests and benchmarks)
        self.rejected = 0  # batches not drawn: a vertex was not finite

    def draw(self, mode: int, points: np.ndarray, colors: np.ndarray | None = None) -> None:
        """Draw ``points`` (N x 3) [m] as primitives ``mode`` (GL_LINES, GL_TRIANGLES...),
        with per-vertex ``colors`` (N x 4 RGBA) or, if None, the current colour. A batch with
        a vertex that is not finite is not drawn (counted in :attr:`rejected`): NaN or
        infinite coordinates never reach the rasteriser."""
        pos = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        n = len(pos)
        if n == 0:
            return
        if not np.all(np.isfinite(pos)):
            self.rejected += 1
            return
        parts = [pos.ravel()]
        if colors is not None:
            col = np.ascontiguousarray(colors, dtype=np.float32).reshape(-1, 4)
            if len(col) != n:
                raise ValueError(f"{len(col)} colours for {n} vertices")
            parts.append(col.ravel())
        data = np.concatenate(parts) if len(parts) > 1 else parts[0]
        A = GL.GL_ARRAY_BUFFER
        if not self._buffer:
            self._buffer = int(GL.glGenBuffers(1))
        GL.glBindBuffer(A, self._buffer)
        GL.glBufferData(A, data.nbytes, None, GL.GL_STREAM_DRAW)  # orphan the last batch
        GL.glBufferSubData(A, 0, data.nbytes, data)
        GL.glEnableClientState(GL.GL_VERTEX_ARRAY)
        GL.glVertexPointer(3, GL.GL_FLOAT, 0, ctypes.c_void_p(0))
        if colors is not None:
            GL.glEnableClientState(GL.GL_COLOR_ARRAY)
            GL.glColorPointer(4, GL.GL_FLOAT, 0, ctypes.c_void_p(12 * n))
        GL.glBindBuffer(A, 0)
        try:
            GL.glDrawArrays(mode, 0, n)
        finally:
            GL.glDisableClientState(GL.GL_COLOR_ARRAY)
            GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
        self.uploads += 1
