"""Reading the `.partial` journal of a running or interrupted study (engine/io/journal.hpp,
formats 2, 3 and 4): the finished runs so far, as the samples of a Results with no tables.

The journal is a private scratch file of one machine: raw RunRecords, each followed by a
checksum over its row number and bytes: format 4 a digest keyed by the study (its config text
and seed), computed by the engine itself (basin._core.journal_record_digests); format 3 FNV-1a
64 over 64-bit words; format 2 FNV-1a byte by byte. Where each field sits in a record is the
engine's own field table, asked of the compiled extension (basin._core.record_layout), so the
package never carries a second copy of the record layout; without the extension a journal
cannot be read. The file is only read, never repaired: a study may still be appending to it.
A torn last record is ignored, records from the first that fails its checksum on are left
out, and so are records past the study's row count (Results.notice says so), as
`basin run --resume` would run or drop them."""

import struct

import numpy as np

from . import config as _config
from . import extension as _extension
from .errors import InvalidResults

MAGIC = b"BASINJNL"
HEADER = struct.Struct("<8sIIQQQQ")  # magic, version, record bytes, seed, rows_total, 2 lengths
FNV_OFFSET = np.uint64(14695981039346656037)
FNV_PRIME = np.uint64(1099511628211)


def _fnv1a_words(rows, data):
    """Format 3: FNV-1a 64 over 64-bit little-endian words, the row number then the row's
    bytes, vectorised over rows: data is uint8 [n, bytes], bytes a multiple of 8."""
    h = np.full(rows.size, FNV_OFFSET, dtype=np.uint64)
    words = np.ascontiguousarray(data).view("<u8")
    with np.errstate(over="ignore"):
        h = (h ^ rows.astype(np.uint64)) * FNV_PRIME
        for j in range(words.shape[1]):
            h = (h ^ words[:, j].astype(np.uint64)) * FNV_PRIME
    return h


def _fnv1a(rows, data):
    """FNV-1a 64 of each row number (u64 LE) followed by that row's bytes, vectorised over
    rows: data is uint8 [n, bytes]."""
    h = np.full(rows.size, FNV_OFFSET, dtype=np.uint64)
    rb = rows.astype("<u8").view(np.uint8).reshape(rows.size, 8)
    with np.errstate(over="ignore"):
        for j in range(8):
            h = (h ^ rb[:, j].astype(np.uint64)) * FNV_PRIME
        for j in range(data.shape[1]):
            h = (h ^ data[:, j].astype(np.uint64)) * FNV_PRIME
    return h


def read(path, results_cls):
    with open(path, "rb") as fh:
        raw = fh.read()
    if len(raw) < HEADER.size:
        raise InvalidResults(f"{path}: too short for a basin journal header")
    magic, version, rec_stride, seed, rows_total, len_cfg, len_ver = HEADER.unpack_from(raw)
    if magic != MAGIC:
        raise InvalidResults(f"{path}: not a basin journal")
    if version not in (2, 3, 4):
        raise InvalidResults(f"{path}: journal format {version}; this package reads formats 2 to 4")
    off = HEADER.size
    if len_cfg > len(raw) or len_ver > len(raw) or off + len_cfg + len_ver > len(raw):
        raise InvalidResults(f"{path}: damaged journal header")
    config_bytes = raw[off:off + len_cfg]
    config_text = config_bytes.decode("utf-8", "replace")
    off += len_cfg
    engine_version = raw[off:off + len_ver].decode("utf-8", "replace")
    off += len_ver
    off = (off + 7) // 8 * 8
    core = _extension.core()
    rec_bytes = int(core.record_bytes)
    if rec_stride != rec_bytes + 8:
        raise InvalidResults(
            f"{path}: written by a build with {rec_stride - 8}-byte records; this build's "
            f"basin._core has {rec_bytes}-byte records (read it with the basin that wrote it)")
    layout = core.record_layout(config_text, path + ":config")
    body = np.frombuffer(raw, dtype=np.uint8, offset=off)
    whole = body.size // rec_stride
    torn = body.size - whole * rec_stride
    recs = body[:whole * rec_stride].reshape(whole, rec_stride)
    data = recs[:, :rec_bytes]
    stored = recs[:, rec_bytes:].copy().view("<u8").reshape(whole)
    if version == 4:
        digests = core.journal_record_digests(config_bytes, int(seed), 0,
                                              np.ascontiguousarray(data).tobytes())
        good = np.asarray(digests, dtype=np.uint64) == stored
    else:
        checksum = _fnv1a_words if version == 3 else _fnv1a
        good = checksum(np.arange(whole, dtype=np.uint64), data) == stored
    bad = np.flatnonzero(~good)
    n = int(bad[0]) if bad.size else whole
    notes = []
    if bad.size:
        notes.append(f"record {n} of {whole} fails its checksum; the {whole - n} records from it "
                     "on are left out")
    if torn:
        notes.append(f"a torn last record ({torn} bytes, still being written) is ignored")
    if n > rows_total:
        notes.append(f"it holds {n} records but the study has {rows_total} rows; the "
                     f"{n - rows_total} records past its end are left out")
        n = int(rows_total)
    data = np.ascontiguousarray(data[:n])
    r = results_cls()
    r.path = path
    r.partial = True
    r.complete = False
    r.engine_version = engine_version
    r.config_text = config_text
    r.config = _config.parse(config_text)
    r.seed = int(seed)
    r.n_rows = n
    r.n_total = int(rows_total)
    r.notice = "; ".join(notes)
    for name, offset, dtype, width, units, description in layout:
        item = np.dtype(dtype).itemsize
        if n == 0:
            cols = np.zeros((0, width), dtype=np.dtype(dtype))
        else:
            cols = np.ndarray((n, width), dtype=np.dtype(dtype), buffer=data,
                              offset=int(offset), strides=(rec_bytes, item)).copy()
        if width == 1:
            v = cols[:, 0]
        elif width == 9:
            v = cols.reshape(n, 3, 3)
        else:
            v = cols
        if name == "outcome":
            v = v.astype(np.int8)
        elif name == "certified":
            v = v.astype(np.int8)
        r._fields[name] = v
        r.units[name] = units
        r.descriptions[name] = description
    sweep = (r.config or {}).get("sweep")
    if sweep and ("values" in sweep or "range" in sweep):
        import pandas as pd

        if "values" in sweep:
            values = [float(v) for v in sweep["values"]]
        else:  # linear and inclusive, the last value exactly `to` (engine/io/config_reader.cpp)
            a, b, c = float(sweep["range"]["from"]), float(sweep["range"]["to"]), int(sweep["range"]["count"])
            values = [a + (b - a) * i / (c - 1) for i in range(c)]
            values[-1] = b
        r.sweep_parameter = r.config["sweep"].get("parameter")
        # The sweep's values only: its statistics are tables of a complete file.
        r.sweep = pd.DataFrame({"value": values})
    return r
