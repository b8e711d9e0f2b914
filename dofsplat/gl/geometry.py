"""The scene's splat records on the GPU: vertex buffers of every LOD level (in chunks below
what llvmpipe can address), the per-view index buffers of what a view draws, and the SH table of
captures."""

import itertools

import moderngl
import numpy as np

from dofsplat import progress
from dofsplat.constants import SH_TABLE_UNIT, SH_TABLE_WIDTH
from dofsplat.errors import DofsplatError
from dofsplat.gl.shaders import set_uniforms
from dofsplat.splats import SPLAT_FIELDS

SPLAT_FORMAT = " ".join(f"{width}f" for _, width in SPLAT_FIELDS)
SPLAT_ATTRIBUTES = tuple(f"in_{name}" for name, _ in SPLAT_FIELDS)


#: Largest GL buffer made, in bytes. llvmpipe fetches vertex attributes with 32-bit offsets:
#: drawing a record that lies beyond 2 GiB into its buffer crashed the process (a segfault in
#: Mesa 22.3, 4e7 records of 60 bytes). GL has no query for such a limit, so the records are
#: split into buffers below it (one buffer up to ~3.5e7 splats).
MAX_BUFFER_BYTES = 2**31 - 1


#: Uploads write this many bytes per call (progress for large ones; no extra host copy).
UPLOAD_STEP_BYTES = 64 * 1024**2


def _upload(ctx: moderngl.Context, parts: list[np.ndarray]) -> list[moderngl.Buffer]:
    """One buffer per array, filled step by step from the array itself, not from a bytes copy
    of it (600 MB at 10^7 records), with a progress bar in bytes."""
    buffers = []
    with progress.bar(sum(p.nbytes for p in parts), "upload", unit="B", unit_scale=True) as done:
        for part in parts:
            buffer = ctx.buffer(reserve=part.nbytes)
            rows = max(1, UPLOAD_STEP_BYTES // part.dtype.itemsize)
            for start in range(0, len(part), rows):
                piece = part[start:start + rows]
                buffer.write(piece, offset=start * part.dtype.itemsize)
                done.update(piece.nbytes)
            buffers.append(buffer)
    return buffers


class SplatGeometry:
    """The scene's splat records (every LOD level), resident on the GPU in chunks of at most
    ``max_buffer_bytes`` each, and per chunk the index buffer of the records a view draws
    from it: a frame uploads only the indices.

    Positions in the draw list map to chunks because a draw list is ascending (models in
    record order, each model's nodes in index order): chunk k draws the slice
    ``index_bounds[k] : index_bounds[k + 1]`` of it.
    """

    def __init__(self, ctx: moderngl.Context, records: np.ndarray,
                 max_buffer_bytes: int = MAX_BUFFER_BYTES, sh: np.ndarray | None = None) -> None:
        self.ctx = ctx
        self.count = len(records)
        self.sh_count = 0 if sh is None else sh.shape[1]
        self.sh_table = None if sh is None else _sh_table(ctx, sh)
        per_chunk = max(1, max_buffer_bytes // records.dtype.itemsize)
        self.record_bounds = [*range(0, self.count, per_chunk), self.count]
        if self.count == 0:  # a zero-size buffer is invalid in GL: one chunk, one dummy record
            self.record_bounds = [0, 0]
        chunks = list(itertools.pairwise(self.record_bounds))
        data = records if self.count else np.zeros(1, records.dtype)
        self.buffers = _upload(ctx, [data[lo:max(hi, lo + 1)] for lo, hi in chunks])
        self.index_buffers = [ctx.buffer(reserve=4 * max(hi - lo, 1)) for lo, hi in chunks]
        self.index_bounds = [0] * len(self.record_bounds)
        self._arrays: dict[tuple[int, int, bool], moderngl.VertexArray] = {}

    @property
    def chunks(self) -> int:
        return len(self.buffers)

    def set_indices(self, indices: np.ndarray) -> None:
        """Upload a draw list: ascending record indices."""
        indices = np.ascontiguousarray(indices, np.uint32)
        if self.chunks > 1 and np.any(indices[1:] <= indices[:-1]):
            raise ValueError("a draw list over several splat buffers must be ascending")
        self.index_bounds = [int(i) for i in np.searchsorted(indices, self.record_bounds)]
        self.index_bounds[-1] = len(indices)
        for k, buffer in enumerate(self.index_buffers):
            lo, hi = self.index_bounds[k], self.index_bounds[k + 1]
            if hi > lo:
                buffer.write(indices[lo:hi] - np.uint32(self.record_bounds[k]))

    def pieces(self, first: int, count: int, indexed: bool = True):
        """(chunk, first, count) of each chunk's share of positions first .. first + count - 1
        of the draw list (``indexed``) or of the records."""
        bounds = self.index_bounds if indexed else self.record_bounds
        for k in range(self.chunks):
            lo, hi = max(first, bounds[k]), min(first + count, bounds[k + 1])
            if hi > lo:
                yield k, lo - bounds[k], hi - lo

    def vertex_array(self, program: moderngl.Program, chunk: int, indexed: bool = True):
        key = (id(program), chunk, indexed)
        if key not in self._arrays:
            self._arrays[key] = self.ctx.vertex_array(
                program, [(self.buffers[chunk], SPLAT_FORMAT, *SPLAT_ATTRIBUTES)],
                index_buffer=self.index_buffers[chunk] if indexed else None,
                index_element_size=4, skip_errors=True,
            )
        return self._arrays[key]

    def bind_sh(self, program: moderngl.Program) -> None:
        """Bind the SH table (captures) and tell ``program`` its coefficients per record."""
        if self.sh_table is not None:
            self.sh_table.use(location=SH_TABLE_UNIT)
        set_uniforms(program, {"sh_count": self.sh_count, "sh_table": SH_TABLE_UNIT})

    def release(self) -> None:
        for vao in self._arrays.values():
            vao.release()
        for buffer in (*self.buffers, *self.index_buffers):
            buffer.release()
        if self.sh_table is not None:
            self.sh_table.release()


def _sh_table(ctx: moderngl.Context, sh: np.ndarray) -> moderngl.Texture:
    """The (N, K, 3) coefficients as an RGB32F texture, SH_TABLE_WIDTH texels a row (splat.vert's
    sh_coefficient()); a one-line error where the implementation's largest side is too small."""
    texels = sh.reshape(-1, 3)
    rows = max(1, -(-len(texels) // SH_TABLE_WIDTH))
    if rows > ctx.info["GL_MAX_TEXTURE_SIZE"]:
        raise DofsplatError(f"{len(sh)} splats of {sh.shape[1]} SH coefficients need an SH table "
                            f"of {rows} rows, beyond this GL's {ctx.info['GL_MAX_TEXTURE_SIZE']}")
    table = np.zeros((rows * SH_TABLE_WIDTH, 3), np.float32)
    table[:len(texels)] = texels
    tex = ctx.texture((SH_TABLE_WIDTH, rows), 3, table, dtype="f4")
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    return tex
