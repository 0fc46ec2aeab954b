"""A movie of an emden run: projected density (and optionally u, which is T up to a
constant) of every snapshot.

RUN_DIR holds snapshot_NNNN.hdf5 files.  For each, the particles are projected along
--axis (z) through the centre of mass (open boundaries) or the box centre (periodic):
each particle's mass is spread over the image with a 2D kernel of its support radius
(SmoothingLength; at least 1.5 pixels), giving the column density Sigma = int rho dl.
--field u adds a panel of the mass-weighted projected specific internal energy.
The colour scale is logarithmic and the same in every frame (percentiles over the run),
and so is the field of view (--width, default: 1.2 x the largest extent of the first
snapshot, or the box).

Writes RUN_DIR/movie/frame_NNNN.png and, where ffmpeg is installed (Debian's ffmpeg),
RUN_DIR/movie/movie.mp4 (--fps frames per second).  Prints frames = ..., mp4 = ... .

Exit status: 0 ok; 2 bad input.
"""

import argparse
import glob
import os
import shutil
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import emden_snap as es  # noqa: E402

AXES = {"x": (1, 2), "y": (0, 2), "z": (0, 1)}


def project(x, y, mass, H, weight, lo, width, npix):
    """Column density of mass (and of mass * weight) on an npix^2 grid [lo, lo + width]^2,
    each particle spread with w(R) = 4 / (pi H^2) (1 - R^2/H^2)^3 (unit integral)."""
    dx = width / npix
    sig = np.zeros((npix, npix))
    wsig = np.zeros((npix, npix)) if weight is not None else None
    Hp = np.maximum(H, 1.5 * dx)
    cx = lo[0] + (np.arange(npix) + 0.5) * dx
    cy = lo[1] + (np.arange(npix) + 0.5) * dx
    for k in range(len(x)):
        h = Hp[k]
        i0 = max(int((x[k] - h - lo[0]) / dx), 0)
        i1 = min(int((x[k] + h - lo[0]) / dx) + 1, npix)
        j0 = max(int((y[k] - h - lo[1]) / dx), 0)
        j1 = min(int((y[k] + h - lo[1]) / dx) + 1, npix)
        if i0 >= i1 or j0 >= j1:
            continue
        qx = (cx[i0:i1] - x[k]) / h
        qy = (cy[j0:j1] - y[k]) / h
        q2 = qx[:, None] ** 2 + qy[None, :] ** 2
        w = np.where(q2 < 1.0, (1.0 - q2) ** 3, 0.0)
        s = w.sum()
        if s <= 0:
            continue
        inside = (x[k] - h >= lo[0] and x[k] + h <= lo[0] + width and
                  y[k] - h >= lo[1] and y[k] + h <= lo[1] + width)
        if inside:
            # normalise on the pixels so that every particle deposits exactly its mass
            stamp = w * (mass[k] / (s * dx * dx))
        else:
            # cut by the edge of the view: the analytic normalisation (only the part inside)
            stamp = w * (mass[k] * 4.0 / (np.pi * h * h))
        sig[i0:i1, j0:j1] += stamp
        if wsig is not None:
            wsig[i0:i1, j0:j1] += stamp * weight[k]
    return sig, wsig


def main(argv):
    p = es.ArgParser(prog="movie.py", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="run folder with snapshot_NNNN.hdf5")
    p.add_argument("--axis", choices=sorted(AXES), default="z", help="line of sight (z)")
    p.add_argument("--field", choices=("density", "u"), default="density",
                   help="density only, or density and u (about T) side by side")
    p.add_argument("--pixels", type=int, default=300, help="image side in pixels (300)")
    p.add_argument("--width", type=es.positive_float, default=None,
                   help="field of view (code length; default from the first snapshot)")
    p.add_argument("--fps", type=es.positive_float, default=8.0, help="MP4 frames per second (8)")
    p.add_argument("--out-dir", help="folder for the frames (default RUN_DIR/movie)")
    p.add_argument("--no-mp4", action="store_true", help="frames only")
    a = p.parse_args(argv)
    if a.pixels < 16:
        p.error("--pixels must be at least 16")
    paths = sorted(glob.glob(os.path.join(a.run_dir, "snapshot_*.hdf5")))
    if not paths:
        raise es.AnalysisError("%s: no snapshot_NNNN.hdf5 files" % a.run_dir)
    out_dir = a.out_dir or os.path.join(a.run_dir, "movie")
    os.makedirs(out_dir, exist_ok=True)
    for old in glob.glob(os.path.join(out_dir, "frame_*.png")):
        os.remove(old)
    i, j = AXES[a.axis]
    labels = "xyz"

    first = es.read_snapshot(paths[0], fields=("h",))
    periodic, blo, bhi = first["box"]
    if a.width is not None:
        width = a.width
    elif periodic:
        width = float(max(bhi[i] - blo[i], bhi[j] - blo[j]))
    else:
        com = np.average(first["pos"], axis=0, weights=first["mass"])
        ext = np.abs(first["pos"] - com).max()
        width = 2.4 * float(ext)
    images = []
    for path in paths:
        snap = es.read_snapshot(path, fields=("h", "u"))
        if periodic:
            c = 0.5 * (blo + bhi)
        else:
            c = np.average(snap["pos"], axis=0, weights=snap["mass"])
        lo = np.array([c[i] - 0.5 * width, c[j] - 0.5 * width])
        H = snap["h"] if "h" in snap else np.full(snap["n"], width / 100.0)
        sig, usig = project(snap["pos"][:, i], snap["pos"][:, j], snap["mass"], H,
                            snap["u"] if a.field == "u" else None, lo, width, a.pixels)
        umap = None
        if usig is not None:
            with np.errstate(invalid="ignore", divide="ignore"):
                umap = np.where(sig > 0, usig / sig, np.nan)
        images.append((snap["time"], lo, sig, umap, os.path.basename(path)))

    pos_all = np.concatenate([im[2][im[2] > 0] for im in images])
    vmax = float(pos_all.max())
    vmin = max(float(np.percentile(pos_all, 5)), vmax * 1e-5)
    if a.field == "u":
        uall = np.concatenate([im[3][np.isfinite(im[3])] for im in images])
        umin, umax = float(np.percentile(uall, 1)), float(uall.max())
        umin = max(umin, umax * 1e-4)
    pyplot = es.plt()
    from matplotlib.colors import LogNorm
    for k, (t, lo, sig, umap, name) in enumerate(images):
        ncol = 2 if a.field == "u" else 1
        fig, axes = pyplot.subplots(1, ncol, figsize=(5.6 * ncol + 0.6, 5.0), squeeze=False)
        ext = [lo[0], lo[0] + width, lo[1], lo[1] + width]
        ax = axes[0][0]
        im = ax.imshow(np.where(sig > 0, sig, vmin * 1e-3).T, origin="lower", extent=ext,
                       norm=LogNorm(vmin=vmin, vmax=vmax), cmap="inferno", interpolation="nearest")
        fig.colorbar(im, ax=ax, label="projected density (code mass / length^2)")
        ax.set_title("projected density, t = %.4g" % t)
        if a.field == "u":
            ax2 = axes[0][1]
            im2 = ax2.imshow(np.where(np.isfinite(umap), umap, umin * 1e-3).T, origin="lower",
                             extent=ext, norm=LogNorm(vmin=umin, vmax=umax), cmap="magma",
                             interpolation="nearest")
            fig.colorbar(im2, ax=ax2, label="mass-weighted u (code units; T up to a constant)")
            ax2.set_title("specific internal energy u, t = %.4g" % t)
        for axx in axes[0]:
            axx.set_xlabel(labels[i])
            axx.set_ylabel(labels[j])
            axx.set_aspect("equal")
        fig.suptitle("%s  %s" % (os.path.basename(os.path.abspath(a.run_dir)), name), fontsize=9)
        fig.tight_layout()
        frame = os.path.join(out_dir, "frame_%04d.png" % k)
        fig.savefig(frame, dpi=90)
        pyplot.close(fig)
    es.report("frames", len(images))
    es.report("frame_dir", out_dir)
    if a.no_mp4:
        return 0
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        print("mp4: skipped (ffmpeg not installed: apt-get install ffmpeg)")
        return 0
    mp4 = os.path.join(out_dir, "movie.mp4")
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-framerate", "%g" % a.fps,
           "-i", os.path.join(out_dir, "frame_%04d.png"), "-vf",
           "scale=trunc(iw/2)*2:trunc(ih/2)*2", "-pix_fmt", "yuv420p", "-c:v", "libx264", mp4]
    rc = subprocess.run(cmd).returncode
    if rc != 0:
        # libx264 may be missing from a minimal ffmpeg: try its default MPEG-4 encoder
        cmd[cmd.index("libx264")] = "mpeg4"
        rc = subprocess.run(cmd).returncode
    if rc != 0:
        raise es.AnalysisError("ffmpeg failed (exit %d) writing %s" % (rc, mp4))
    es.report("mp4", mp4)
    return 0


if __name__ == "__main__":
    es.main_wrapper(main)
