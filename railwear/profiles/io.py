"""Reading and writing profile files.

:func:`load` reads SIMPACK/CONTACT profile files (``.prw`` wheel, ``.prr``
rail; their processing keys are applied in SIMPACK's order), the field
formats MiniProf (``.whl`` wheel, ``.ban`` rail) and Vampire (``.whe``,
``.rai``) (:mod:`~railwear.profiles.fieldformats`), and plain two-column
text/CSV tables. Measured data are curated on reading
(:mod:`~railwear.profiles.repair`; by default for the field formats), with
the report in ``Profile.meta["repair"]``. :func:`save` writes the two-column
text format (with the wheel's flange back in its header), SIMPACK ``.prw`` /
``.prr`` and MiniProf ``.whl`` / ``.ban``, all read back by :func:`load`.
Files are read as UTF-8; a byte-order mark is dropped.
"""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np

from ..errors import ProfileError
from . import fieldformats as ff
from .checks import check_shape, set_flange_back
from .measures import FLANGE_BACK_Y
from .repair import repair_points
from .points import KINDS, units_factor, validate_points
from .profile import Profile, apply_smoothing, sampled_profile

__all__ = ["load", "save", "filter_lambda", "FORMATS"]

_NUM_SPLIT = re.compile(r"[,;\s]+")
_BLOCK = re.compile(r"[a-z0-9_.]+\.(begin|end)")

# the flange back stated in the header that save() writes: "flange_back_y = -70 mm"
_FB_KEY = re.compile(r"flange_back_y\s*=\s*([-+0-9.eE]+)\s*(mm|m)\b")


def _parse_simpack(text, path):
    """Parse a SIMPACK .prw/.prr file: {key: value} and the (n, >=2) point block."""
    keys = {}
    rows = []
    in_points = False
    block = ""
    opened = []  # the blocks begun and not yet ended, outermost first
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("!", 1)[0].strip()
        if not line:
            continue
        low = line.lower()
        if _BLOCK.fullmatch(low):
            name, _, what = low.rpartition(".")
            if what == "begin":
                opened.append(name)
            elif opened and opened[-1] == name:
                opened.pop()
            elif name in opened:
                raise ProfileError(
                    f"{path}:{lineno}: {line} while the {opened[-1]} block is still open: "
                    f"{opened[-1]}.end is missing (a damaged file)")
            else:
                raise ProfileError(f"{path}:{lineno}: {line} without {name}.begin (a damaged file)")
            if name == "point":
                in_points = what == "begin"
            elif what == "begin":
                block = name + "."
            else:
                block = ""
            continue
        if in_points:
            try:
                vals = [float(v) for v in _NUM_SPLIT.split(line) if v]
            except ValueError:
                raise ProfileError(f"{path}:{lineno}: cannot read profile point {raw.strip()!r}") from None
            if len(vals) < 2:
                raise ProfileError(f"{path}:{lineno}: a profile point needs y and z, got {raw.strip()!r}")
            rows.append(vals[:2])
            continue
        if "=" in line:
            k, v = line.split("=", 1)
            k = k.strip().lower()
            # header keys keep their block prefix ("header.type" vs the spline's data "type")
            keys[("header." + k) if block == "header." else k] = v.strip().strip("'\"")
    if not rows:
        raise ProfileError(f"{path}: no point.begin ... point.end block with profile points found")
    if opened:
        missing = ", ".join(f"{b}.end" for b in reversed(opened))
        raise ProfileError(
            f"{path}: the file ends inside its {opened[-1]} block without {missing}: it is truncated "
            f"({len(rows)} points read); use the complete file")
    return keys, np.asarray(rows, dtype=np.float64)


def _parse_table(text, path):
    """Parse a two-column text table: the (n, 2) array of (y, z) rows."""
    rows = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = re.split(r"[#!]", raw, maxsplit=1)[0].strip()
        if not line:
            continue
        parts = [v for v in _NUM_SPLIT.split(line) if v]
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            if not rows:
                continue  # a header line such as "y,z"
            raise ProfileError(f"{path}:{lineno}: cannot read {raw.strip()!r} as two numbers (y, z)") from None
        if len(vals) < 2:
            raise ProfileError(f"{path}:{lineno}: expected two columns (y, z), got {raw.strip()!r}")
        rows.append(vals[:2])
    if not rows:
        raise ProfileError(f"{path}: no (y, z) data found")
    return np.asarray(rows, dtype=np.float64)


def _fkey(keys, name, default):
    """The SIMPACK key ``name`` as a number, ``default`` where the file lacks it."""
    v = keys.get(name)
    if v is None:
        return default
    try:
        return float(v)
    except ValueError:
        raise ProfileError(f"SIMPACK key {name} = {v!r} is not a number") from None


_MINIPROF = {".whl": "wheel", ".ban": "rail"}
_VAMPIRE = {".whe": "wheel", ".rai": "rail"}
#: a rail's origin is moved to its highest point where that lies farther from it [m]
_TOP_TOL = 1e-5
#: the formats :func:`save` writes, by name (and the suffixes :func:`load` knows them by)
FORMATS = ("csv", "prw", "prr", "whl", "ban")


def _sniff(path, text):
    """The format of a profile file: "simpack", "miniprof", "vampire" or "table"."""
    suf = path.suffix.lower()
    first = text.lstrip().split("\n", 1)[0].strip().upper()
    if suf in (".prw", ".prr") or re.search(r"^\s*point\.begin", text, re.M | re.I):
        return "simpack"
    if suf in _VAMPIRE or first in ("WHEELPROFILE", "RAILPROFILE"):
        return "vampire"
    head = "\n".join(text.lstrip().splitlines()[:3]).upper()
    if suf in _MINIPROF or "MINIPROF" in head or re.search(r"^\s*columndef\s*=", text, re.M | re.I):
        return "miniprof"
    return "table"


def _rail_top(y, z):
    """(y, z) [m] of a rail's highest point: the vertex of the parabola through the highest sample and its
    neighbours (the crown between samples), else the highest sample."""
    i = int(np.argmax(z))
    if 0 < i < y.size - 1:
        yy, zz = y[i - 1:i + 2], z[i - 1:i + 2]
        if np.ptp(yy) > 0 and np.all(np.diff(yy) != 0):
            c = np.polyfit(yy - y[i], zz, 2)
            if c[0] < 0:
                yv = -c[1] / (2 * c[0])
                if yy.min() - y[i] <= yv <= yy.max() - y[i]:
                    return float(y[i] + yv), float(np.polyval(c, yv))
    return float(y[i]), float(z[i])


def _to_top(y, z):
    """(y, z) moved so that the highest point is the origin (railwear's rail frame)."""
    y0, z0 = _rail_top(y, z)
    return y - y0, z - z0


def _read_field(fmt, path, text, kind, factor, side):
    """Points [m] of a field-format file in railwear's frame; (y, z, meta, y_mirror, fb_file, rail_top)."""
    meta = {}
    if fmt == "miniprof":
        file_kind = _MINIPROF.get(path.suffix.lower())
        if file_kind is not None and file_kind != kind:
            raise ProfileError(f"{path}: a MiniProf {path.suffix} file holds a {file_kind} profile but kind={kind!r}")
        X, Y, header, n_comm = ff.parse_miniprof(text, path)
        meta.update(header=header, commented_points=n_comm)
        meta["side"] = next((str(v).lower() for k, v in header.items() if k.lower() == "side"), None)
        meta["header_measures"] = {k: header[k] * 1e-3 for k in ("Sd", "Sh", "qR") if isinstance(header.get(k), float)}
        if kind == "wheel":
            x0 = ff.MINIPROF_WHEEL_X0
            return X * factor - x0, Y * factor, meta, -x0, -x0, False
        return -X * factor, -Y * factor, meta, 0.0, None, True
    file_kind, y, z, info = ff.parse_vampire(text, path, side or "right")
    if file_kind != kind:
        raise ProfileError(f"{path}: the Vampire file holds a {file_kind} profile but kind={kind!r}")
    meta.update(header=info, side=side or "right")
    if kind == "wheel":
        datum = info["datum"] * factor
        return (y - 0.5 * info["flangeback"]) * factor - datum, z * factor, meta, 0.0, -datum, False
    return y * factor, z * factor, meta, 0.0, None, True


def filter_lambda(filter_length, spacing) -> float:
    """Smoothing parameter lam [m^3] of :meth:`Profile.smoothed` for a filter length [m].

    A smoothing spline on points ``spacing`` [m] apart passes a wave of
    wavelength l with the gain 1 / (1 + lam (2 pi / l)^4 / spacing); lam is
    chosen so that the gain is 1/2 at l = ``filter_length``: shorter waves
    (measurement noise) are removed, longer ones (the profile) kept.
    """
    L, h = float(filter_length), float(spacing)
    if not (np.isfinite(L) and L > 0 and np.isfinite(h) and h > 0):
        raise ProfileError(f"filter_length must be a positive length [m], got {filter_length!r}")
    return (L / (2.0 * math.pi)) ** 4 / h


def load(path, *, kind, units="mm", smoothing=None, mirror_y=False, mirror_z=False, name=None, flange_back=None,
         check=True, repair=None, side=None, filter_length=None) -> Profile:
    """Read a profile file.

    Two formats are recognised:

    * SIMPACK/CONTACT ``.prw`` (wheel) / ``.prr`` (rail), recognised by the
      suffix or a ``point.begin`` block. The header's ``type`` (0 rail,
      1 wheel) must match ``kind``. The file's processing steps are applied
      in SIMPACK's order: ``point.dist.min``, ``shift.y/z``, ``rotate``
      (counter-clockwise in (y, z), angle in the file's angle unit),
      ``bound.*`` (only where min < max), ``mirror.y/z``, ``inversion`` and
      ``units.len.f`` (file lengths per metre; it overrides ``units``).
      SIMPACK profiles are given with z pointing down: a wheel's z is then
      already the radius increase, a rail's z is negated (z up here). A file
      that ends inside a block (no ``point.end``, ``spline.end``) is
      truncated: :class:`ProfileError`.
    * MiniProf ``.whl`` (wheel) / ``.ban`` (rail), recognised by the
      suffix, a ``MINIPROF`` line or a ``ColumnDef=`` key: the header
      (``Key=Value`` lines or the older style with its ``(Sd/Sh/qR)`` line)
      goes to ``meta["header"]``, the gauge's Sd/Sh/qR to
      ``meta["header_measures"]`` [m], ``Side`` to ``meta["side"]``; lines
      starting with ``"`` (deselected points) are comments. A wheel's X runs
      from the inner face (y = X - 70 mm); a rail's X and Y are -y and -z
      and its origin is moved to its highest point
      (:mod:`~railwear.profiles.fieldformats` states the sources).
    * Vampire ``.whe`` / ``.rai``: the ``side`` profile ("right" by
      default; the left one is mirrored into the right-side frame); a wheel
      placed by its TREADDATUM and FLANGEBACK lines, a rail's origin moved
      to its highest point.
    * plain text/CSV: two columns ``y z`` (comma, semicolon or whitespace
      separated, '#' and '!' start comments, a leading header line is
      skipped), already in the profile frame of ``kind``, in ``units``.

    Measured data are repaired (``repair``; by default for the MiniProf and
    Vampire formats): NaN points dropped, duplicates merged, fold-backs and
    loops removed, a mirrored orientation detected from the side faces, the
    order made increasing in y, gaps reported; the
    :class:`~railwear.profiles.repair.RepairReport` is
    ``meta["repair"]``. A MiniProf or Vampire wheel whose measured inner
    face reaches beyond the nominal one (gauge noise) gets its flange back
    at its smallest y, noted in the report.

    The flange back of a wheel (:attr:`Profile.flange_back`, which places
    the tape circle in the wheelset) is, in this order: ``flange_back=``
    where given; what the file's frame states: a SIMPACK ``.prw`` file has
    its y origin on the nominal rolling (tape) circle, and the format has no
    key for the inner face, which EN 13715 / UIC 510-2 put 70 mm from it, so
    y = -0.070 m (a file whose points reach beyond that raises
    :class:`ProfileError`: give ``flange_back=``); a table written by
    :func:`save` states it in its header (``flange_back_y = -70 mm``);
    otherwise the smallest y of the points. The file's smallest y is the
    flange back only where the file holds that point: the Manchester
    benchmark's S1002 starts at y = -69.61 mm.

    Parameters
    ----------
    path : str or path-like
        The file.
    kind : {"wheel", "rail"}
        Which body the profile belongs to (its frame).
    units : {"mm", "m"}
        Length unit of the file's numbers (ignored where a SIMPACK file gives
        ``units.len.f``).
    smoothing : None, "gcv" or float
        As in :func:`railwear.profiles.from_points`.
    mirror_y, mirror_z : bool
        Flip the data after reading (for files written in another convention).
    name : str, optional
        Label of the profile (default: the file's comment or name).
    flange_back : float, optional
        Wheels: the y [m] of the flange back (inner face of the wheel) in
        railwear's wheel frame, i.e. after the file's processing, the unit
        conversion and ``mirror_y`` (-0.070 for a standard wheel whose file
        puts y = 0 on the tape circle). Default: the rule above.
    check : bool
        Refuse data that do not look like a ``kind`` profile in its frame
        (a rail file read as the wheel, a wheel flipped in y or z); the
        message names the option that fixes it (``mirror_y=True``,
        ``mirror_z=True``, ``kind=``, ``units=``). ``False`` skips this
        check for an unusual profile; see
        :func:`railwear.profiles.from_points`.
    repair : bool, optional
        Curate the points (:func:`railwear.profiles.repair.repair_points`)
        before they are checked. Default: True for MiniProf and Vampire
        files, False for SIMPACK files and tables (which then must be clean).
    side : {"left", "right"}, optional
        Vampire files: which of the two profiles to read (default "right").
    filter_length : float, optional
        Smooth the points with the smoothing spline of
        :meth:`Profile.smoothed` whose gain is 1/2 at this wavelength [m]
        (:func:`filter_lambda`); instead of ``smoothing``.

    Returns
    -------
    Profile
        A sampled profile in metres; ``meta`` records the source and format.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise ProfileError(f"profile file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise ProfileError(f"cannot read the profile file {path}: {exc}") from exc
    text = text.lstrip("\ufeff")  # a byte-order mark repeated or left by a re-encoding
    meta = {"source": str(path)}
    fb_file = None
    fmt = _sniff(path, text)
    y_mirror, rail_top = 0.0, False
    if fmt in ("miniprof", "vampire"):
        if kind not in KINDS:
            raise ProfileError(f"kind must be 'wheel' or 'rail', got {kind!r}")
        factor, unit_label = units_factor(units), units
        y, z, fmeta, y_mirror, fb_file, rail_top = _read_field(fmt, path, text, kind, factor, side)
        meta.update(fmeta, format=fmt, units_in=units)
        fname = path.name
        simpack = False
    elif fmt == "simpack":
        keys, pts = _parse_simpack(text, path)
        ftype = keys.get("header.type")
        if ftype is not None:
            try:
                file_kind = {0: "rail", 1: "wheel"}[int(float(ftype))]
            except (KeyError, ValueError):
                file_kind = None
            if file_kind is not None and kind in KINDS and file_kind != kind:
                raise ProfileError(f"{path}: the file holds a {file_kind} profile (type = {ftype}) but kind={kind!r}")
        y, z = pts[:, 0].copy(), pts[:, 1].copy()
        dmin = _fkey(keys, "point.dist.min", 0.0)
        if dmin > 0:
            keep = [0]
            for i in range(1, y.size):
                if math.hypot(y[i] - y[keep[-1]], z[i] - z[keep[-1]]) >= dmin:
                    keep.append(i)
            y, z = y[keep], z[keep]
        y += _fkey(keys, "shift.y", 0.0)
        z += _fkey(keys, "shift.z", 0.0)
        ang = _fkey(keys, "rotate", 0.0) / _fkey(keys, "units.ang.f", 1.0)
        if ang:
            c, s = math.cos(ang), math.sin(ang)
            y, z = c * y - s * z, s * y + c * z
        for ax, arr in (("y", y), ("z", z)):
            lo, hi = _fkey(keys, f"bound.{ax}.min", 1.0), _fkey(keys, f"bound.{ax}.max", 0.0)
            if lo < hi:
                m = (arr >= lo) & (arr <= hi)
                y, z = y[m], z[m]
        if int(_fkey(keys, "mirror.y", 0)):
            y = -y
        if int(_fkey(keys, "mirror.z", 0)):
            z = -z
        if int(_fkey(keys, "inversion", 0)):
            y, z = y[::-1].copy(), z[::-1].copy()
        lenf = _fkey(keys, "units.len.f", None)
        if lenf is not None:
            if not lenf > 0:
                raise ProfileError(f"{path}: units.len.f must be > 0, got {lenf}")
            factor, unit_label = 1.0 / lenf, f"units.len.f={lenf:g}"
        else:
            factor, unit_label = units_factor(units), units
        if kind == "rail":
            z = -z  # SIMPACK z down -> rail frame z up
        meta.update({"format": "simpack", "header": keys, "units_in": unit_label})
        fname = keys.get("comment") or path.name
        simpack = True
        if kind == "wheel":
            fb_file = FLANGE_BACK_Y
    else:
        pts = _parse_table(text, path)
        y, z = pts[:, 0], pts[:, 1]
        factor, unit_label = units_factor(units), units
        meta.update({"format": "table", "units_in": units})
        fname = path.name
        simpack = False
        first = text.lstrip().split("\n", 1)[0]
        m = _FB_KEY.search(first) if first.startswith("# railwear profile") else None
        if m is not None and kind == "wheel":
            fb_file = float(m.group(1)) * (1e-3 if m.group(2) == "mm" else 1.0)
    field = fmt in ("miniprof", "vampire")
    if field:
        factor = 1.0  # already in metres
    if mirror_y:
        y = 2.0 * y_mirror - y if field else -y
    if mirror_z:
        z = -z
    hint_units = {1e-3: "mm", 1.0: "m"}.get(factor if not field else units_factor(units), unit_label)
    if repair is None:
        repair = field
    if repair:
        y, z = (np.asarray(v, dtype=np.float64) * factor for v in (y, z))
        factor = 1.0
        _check_extent_early(y, z, kind, hint_units)
        y, z, report = repair_points(y, z, kind, y_mirror=y_mirror, normalise=_to_top if rail_top else None)
        meta["repair"] = report
    y, z = validate_points(y, z, kind, factor, hint_units)
    if rail_top:
        y0, z0 = _rail_top(y, z)
        if math.hypot(y0, z0) > _TOP_TOL:
            if "repair" in meta:
                meta["repair"].notes.append(
                    f"moved the origin to the rail's highest point (it lay at y = {y0 * 1e3:.4f} mm, "
                    f"z = {z0 * 1e3:.4f} mm in the file's frame)")
            y, z = y - y0, z - z0
    if field and fb_file is not None and kind == "wheel" and flange_back is None:
        ymin = float(np.min(y))
        if ymin < fb_file - 1e-5:
            note = (f"the measured inner face reaches {(fb_file - ymin) * 1e3:.3f} mm beyond the nominal one "
                    f"(y = {fb_file * 1e3:.1f} mm): flange back taken at the smallest y")
            if "repair" in meta:
                meta["repair"].notes.append(note)
            fb_file = ymin
    if filter_length is not None:
        if smoothing is not None:
            raise ProfileError("give smoothing= or filter_length=, not both")
        d = np.hypot(np.diff(y), np.diff(z))
        smoothing = filter_lambda(filter_length, float(np.mean(d[d > 0])) if np.any(d > 0) else 1.0)
    p = sampled_profile(y, z, kind=kind, name=name if name is not None else fname, analytic=False, meta=meta)
    if check:
        check_shape(p.y, p.z, kind, source=str(path), z_flips_with_kind=simpack)
    set_flange_back(p, flange_back, default=fb_file, source=str(path))
    return apply_smoothing(p, smoothing)


def _check_extent_early(y, z, kind, units):
    """The unit check of :func:`validate_points` on the finite points, before a repair."""
    good = np.isfinite(y) & np.isfinite(z)
    if np.count_nonzero(good) >= 4:
        validate_points(y[good], z[good], kind, 1.0, units)


def save(profile: Profile, path, *, units="mm", format=None, side=None, measures=None) -> None:
    """Write a profile in a format that :func:`load` reads back.

    Formats (``format``; default from the suffix of ``path``, else "csv"):

    * ``"csv"``: two columns (y z) in ``units``, railwear's frame; the header
      line names the profile, its kind and unit and, for a wheel, its flange
      back (:attr:`Profile.flange_back`), which :func:`load` reads;
    * ``"prw"`` / ``"prr"``: SIMPACK wheel / rail file in mm, SIMPACK's frame
      (z down; :func:`~railwear.profiles.fieldformats.write_simpack`);
    * ``"whl"`` / ``"ban"``: MiniProf wheel / rail file in mm, MiniProf's
      frame (:func:`~railwear.profiles.fieldformats.write_miniprof`), with
      ``side`` and the Sd/Sh/qR of ``measures`` (a wheel's are computed
      where not given) in its header.

    The numbers carry 1e-9 mm or 12 significant digits, so ``load`` gives
    the points back within 1e-6 mm.

    Parameters
    ----------
    profile : Profile
    path : str or path-like
        The file to write (overwritten).
    units : {"mm", "m"}
        Length unit of the "csv" format (the others are in mm).
    format : {"csv", "prw", "prr", "whl", "ban"}, optional
    side : {"left", "right"}, optional
        MiniProf: the ``Side`` key.
    measures : WheelMeasures, optional
        MiniProf wheels: the measures written to the header.
    """
    fmt = format
    if fmt is None:
        suf = pathlib.Path(path).suffix.lower().lstrip(".")
        fmt = suf if suf in FORMATS else "csv"
    fmt = str(fmt).lower()
    if fmt not in FORMATS:
        raise ProfileError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
    if fmt in ("prw", "prr", "whl", "ban"):
        want = {"prw": "wheel", "whl": "wheel", "prr": "rail", "ban": "rail"}[fmt]
        if profile.kind != want:
            raise ProfileError(f"format {fmt!r} holds a {want} profile; {profile.name or 'this profile'} is a "
                               f"{profile.kind} (use {'prw or whl' if profile.kind == 'wheel' else 'prr or ban'})")
        if fmt in ("prw", "prr"):
            ff.write_simpack(profile, path)
            return
        if measures is None and profile.kind == "wheel":
            from .measures import wheel_measures

            try:
                measures = wheel_measures(profile)
            except ProfileError:
                measures = None  # a profile the gauge cannot measure: no Sd/Sh/qR keys
        ff.write_miniprof(profile, pathlib.Path(path), side=side, measures=measures)
        return
    f = 1.0 / units_factor(units)
    header = f"railwear profile {profile.name!r} kind={profile.kind}; columns y z [{units}] in the {profile.kind} frame"
    if profile.kind == "wheel":
        header += f"; flange_back_y = {profile.flange_back * f:.12g} {units}"
    np.savetxt(path, np.stack([profile.y * f, profile.z * f], axis=1), fmt="%.12e", header=header, comments="# ")

