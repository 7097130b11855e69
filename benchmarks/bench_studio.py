"""Benchmark: solver updates per second while dragging a vertex of a 32×32 Miura-ori.

What ``fabkit studio`` does on every mouse move is one design step: the drag
displacement of the grabbed vertex projected on the tangent space of Eq. 8 (Eq. 9),
then Newton–Raphson back to ``|c|∞ <= 1e-10``. Measured through the public API:

- ``DesignSolver.run([Drag(k, δ, follow=False)], steps=1)`` — Eq. 9 projection of the
  cursor move (``DesignSolver.step``);
- ``DesignSolver.run([Drag(k, δ)], steps=1)`` — the least-norm valid move that takes
  the vertex along (``follow``);
- ``StudioSession.drag`` + the JSON of the light state the page gets (vertices as
  base64 float32) — the studio's update (projection scaled so the vertex advances by
  the cursor distance, as the page sends it), in this process, for each of
  :data:`VARIANTS` (the settings before issue #23; today's path with SuperLU
  refactorisations and CG on a stale factor; the supernodal Cholesky; a fresh factor
  per update with chord Newton, with the fundamental supernodes and row-by-row
  triangular solves as before relaxed amalgamation, and the default), interleaved
  update by update in the same run;
- the factorisation of the studio's J Jᵀ alone, the same supernodal variants
  interleaved (:func:`bench_factor`);
- a cProfile (CPU time) of the studio update: the Eq. 9 solve and the Newton
  correction, and across both the factorisations of ``J Jᵀ``, the back-substitutions,
  the evaluations of c(x) / J, the JSON; with the counts per update;
- ``POST /api/drag`` to a real ``fabkit studio`` server on 127.0.0.1 — the update end
  to end (HTTP, JSON both ways): wall time per request at the client and the server
  process's CPU time per update (from /proc), unless ``--no-http``.

The peer is the dense ``numpy.linalg.pinv`` implementation a naive design tool would
use (Δx = (I − J⁺J)Δx0, Newton with J⁺ recomputed per iteration), run in the same
session on the same drag. Each mode drags the centre vertex by 0.05 % of the model
diagonal per update (a slow hand at 60 mouse events per second), 40 updates; the
rate is from the median update time, wall clock and process CPU time (the machine
may be shared).

Usage::

    python benchmarks/bench_studio.py            # N = 32
    python benchmarks/bench_studio.py --n 16 --no-dense
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _mesh(N: int):
    from fabkit import origami
    m = origami.miura_ori(N, N, a=10.0, b=10.0, alpha=math.radians(70))
    return m, np.asarray(m.fold(1.0))


def _direction() -> np.ndarray:
    d = np.array([0.6, -0.3, 0.75])
    return d / np.linalg.norm(d)


def _time(fn, updates: int) -> dict[str, float]:
    wall, cpu = [], []
    for i in range(updates):
        w, c = time.perf_counter(), time.process_time()
        fn(i)
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return {"wall": float(np.median(wall)), "cpu": float(np.median(cpu))}


def bench_solver(N: int, updates: int, follow: bool) -> tuple[dict[str, float], float]:
    from fabkit.origami import DesignSolver, Drag
    m, X = _mesh(N)
    s = DesignSolver(m, X)
    k = (N // 2) * (N + 1) + N // 2
    step = 0.0005 * float(np.linalg.norm(np.ptp(X, axis=0))) * _direction()
    s.run([Drag(k, step, follow=follow)], steps=1)  # first factorisation, not timed
    t = _time(lambda i: s.run([Drag(k, step, follow=follow)], steps=1), updates)
    return t, float(np.abs(s.residual()).max())


#: the studio update variants measured in the same run: name -> settings (module
#: attribute -> value, set for the run and restored after)
VARIANTS: dict[str, dict[str, object]] = {
    "before #23 (1e-6 Eq. 9, no prediction)": {
        "fabkit.studio.session.DRAG_NORMAL_ATOL": 0.0,
        "fabkit.studio.session.DRAG_PREDICT": False,
        "fabkit.origami.design_linalg.CHOLESKY": False,
        "fabkit.studio.session.DRAG_REFACTOR": False},
    "SuperLU refactorisations (today's path)": {
        "fabkit.origami.design_linalg.CHOLESKY": False,
        "fabkit.studio.session.DRAG_REFACTOR": False,
        "fabkit.studio.session.DRAG_PREDICT": True},
    "supernodal Cholesky refactorisations": {
        "fabkit.origami.design_linalg.CHOLESKY": True,
        "fabkit.studio.session.DRAG_REFACTOR": False,
        "fabkit.studio.session.DRAG_PREDICT": True},
    "Cholesky, a fresh factor per update, prediction": {
        "fabkit.origami.design_linalg.CHOLESKY": True,
        "fabkit.studio.session.DRAG_REFACTOR": True,
        "fabkit.studio.session.DRAG_PREDICT": True},
    "Cholesky, fresh factor, fundamental supernodes, row trsm": {
        "fabkit.origami.design_linalg.CHOLESKY": True,
        "fabkit._util.supernodal.RELAX": False,
        "fabkit._util.supernodal._BLOCK": 1 << 30,
        "fabkit.studio.session.DRAG_REFACTOR": True,
        "fabkit.studio.session.DRAG_PREDICT": False},
    "Cholesky, fresh factor per update (the default)": {
        "fabkit.origami.design_linalg.CHOLESKY": True,
        "fabkit.studio.session.DRAG_REFACTOR": True,
        "fabkit.studio.session.DRAG_PREDICT": False},
    "Cholesky, fresh factor per update, tol 1e-9": {
        "fabkit.origami.design_linalg.CHOLESKY": True,
        "fabkit.studio.session.DRAG_REFACTOR": True,
        "fabkit.studio.session.DRAG_PREDICT": False,
        "fabkit.studio.session.DRAG_TOL": 1e-9},
}


def _apply(settings: dict[str, object]) -> dict[str, object]:
    """Set ``module.attr`` values; returns the old ones (missing attributes skipped)."""
    import importlib
    old: dict[str, object] = {}
    for key, val in settings.items():
        mod, attr = key.rsplit(".", 1)
        try:
            m = importlib.import_module(mod)
        except ImportError:
            continue
        if hasattr(m, attr):
            old[key] = getattr(m, attr)
            setattr(m, attr, val)
    return old


def bench_sessions(N: int, updates: int, variants: dict[str, dict[str, object]]
                   ) -> dict[str, tuple[dict[str, float], float]]:
    """The studio's drag update and the JSON the page gets back, per variant (its
    settings in force during its updates, see :data:`VARIANTS`). The variants'
    sessions drag the same vertex along the same path, one update each in turn, so a
    change of the machine's load hits all of them alike."""
    import json
    try:
        import fabkit.studio.session as ss
    except ImportError:  # an older fabkit (benchmarking the solver before the studio)
        return {}
    k = (N // 2) * (N + 1) + N // 2
    runs = []
    for name, settings in variants.items():
        old = _apply(settings)
        try:
            m, X = _mesh(N)
            s = ss.StudioSession(m.with_coords(X))
            x0 = np.array(s.solver.X[k])
            step = 0.0005 * s.diagonal * _direction()
            s.drag(k, x0 + step)  # the first factorisation, not timed
        finally:
            _apply(old)
        runs.append((name, settings, s, x0, step, [], []))
    for i in range(updates):
        for _name, settings, s, x0, step, wall, cpu in runs:
            old = _apply(settings)
            try:
                w, c = time.perf_counter(), time.process_time()
                s.drag(k, x0 + (i + 2) * step)
                json.dumps(s.state(full=False, encoding="f32"))
                wall.append(time.perf_counter() - w)
                cpu.append(time.process_time() - c)
            finally:
                _apply(old)
    return {name: ({"wall": float(np.median(wall)), "cpu": float(np.median(cpu))},
                   float(s.state(full=False)["residual"]))
            for name, _st, s, _x0, _step, wall, cpu in runs}


def profile_session(N: int, updates: int) -> dict[str, float] | None:
    """Where one studio drag update spends its time: cProfile over ``updates`` updates
    (``StudioSession.drag`` + the JSON of the page's reply), per update, in ms of the
    profiled run (of CPU time (profiling adds some), with the counts of the work done."""
    import cProfile
    import json
    import pstats
    m, X = _mesh(N)
    try:
        import fabkit.studio.session as ss
        s = ss.StudioSession(m.with_coords(X))
    except ImportError:
        return None
    k = (N // 2) * (N + 1) + N // 2
    x0 = np.array(s.solver.X[k])
    step = 0.0005 * s.diagonal * _direction()
    s.drag(k, x0 + step)
    sol = s.solver
    f0, p0 = sol.factorizations, sol.pcg_iterations
    newton = [0]

    def run() -> None:
        for i in range(updates):
            s.drag(k, x0 + (i + 2) * step)
            newton[0] += sol.last_newton
            json.dumps(s.state(full=False, encoding="f32"))
    prof = cProfile.Profile(time.process_time)  # CPU time: the machine may be shared
    w = time.process_time()
    prof.runcall(run)
    total = time.process_time() - w
    st = pstats.Stats(prof)

    def cum(name: str, file: str = "fabkit") -> tuple[float, int]:
        t, n = 0.0, 0
        for (fn, _line, func), (_cc, nc, _tt, ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
            if func == name and file in fn:
                t += ct
                n += nc
        return t, n
    t_proj, _ = cum("project")
    t_adv, _ = cum("_advance")
    t_fact, _ = cum("__init__", "design_linalg")  # _NormalFactor (+ its trivial wrappers)
    t_lu, n_lu = cum("<method 'solve' of 'SuperLU' objects>", "")
    t_ch, n_ch = cum("solve", "supernodal")
    t_lu, n_lu = t_lu + t_ch, n_lu + n_ch
    t_val, n_val = cum("_values")
    t_state, _ = cum("state", "studio")
    t_dump, _ = cum("dumps", "json")
    u = 1e3 / updates
    return {"total": total * u, "project": t_proj * u, "newton": t_adv * u,
            "factor": t_fact * u, "lu_solve": t_lu * u, "eval": t_val * u,
            "json": (t_state + t_dump) * u,
            "n_lu": n_lu / updates, "n_eval": n_val / updates,
            "newton_it": newton[0] / updates, "pcg_it": (sol.pcg_iterations - p0) / updates,
            "factorizations": (sol.factorizations - f0) / updates}


def _proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) so far of process ``pid`` and its descendants still
    running (Linux /proc): ``fabkit studio`` serves from a child of its supervising
    parent (fabkit._util.supervise)."""
    total = 0.0
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo.extend(int(c) for c in f.read().split())
        except (OSError, ValueError):  # the process ended meanwhile
            continue
    return total


def bench_http(N: int, updates: int) -> tuple[dict[str, float], float] | None:
    """``POST /api/drag`` to a ``fabkit studio`` process: the update end to end."""
    import json
    import re
    import subprocess
    import sys
    import tempfile
    import urllib.request
    if not os.path.exists("/proc/self/stat"):
        return None
    spec = f"miura:rows={N},cols={N},a=10,b=10,alpha_deg=70"
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.Popen([sys.executable, "-m", "fabkit", "studio", "--generate", spec,
                                 "--port", "0", "--no-browser", "--out", out],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stdout is not None
            m = re.search(r"http://127\.0\.0\.1:\d+/", proc.stdout.readline())
            if not m:
                return None
            url = m.group(0)

            def call(path: str, body: dict | None = None) -> dict:
                data = None if body is None else json.dumps(body).encode()
                req = urllib.request.Request(url + path, data=data,
                                             headers={"Content-Type": "application/json"})
                with urllib.request.urlopen(req, timeout=600) as r:
                    return json.loads(r.read())
            st = call("api/state?light=1")
            k = (N // 2) * (N + 1) + N // 2
            X = np.asarray(st["vertices"])
            x0 = X[k]
            step = 0.0005 * float(np.linalg.norm(np.ptp(X, axis=0))) * _direction()
            call("api/drag", {"vertex": k, "target": (x0 + step).tolist(), "begin": True})
            wall, cpu, res = [], [], 0.0
            for i in range(updates):
                w, c = time.perf_counter(), _proc_cpu(proc.pid)
                r = call("api/drag", {"vertex": k, "target": (x0 + (i + 2) * step).tolist(),
                                      "encoding": "f32"})
                wall.append(time.perf_counter() - w)
                cpu.append(_proc_cpu(proc.pid) - c)
                res = max(res, float(r["residual"]))
            # /proc ticks are 10 ms: the mean, not the median, of the server's CPU time
            return {"wall": float(np.median(wall)), "cpu": float(np.mean(cpu))}, res
        finally:
            proc.terminate()
            proc.wait(timeout=30)


def bench_factor(N: int, rounds: int = 15, reps: int = 5) -> dict[str, dict[str, float]] | None:
    """The factorisation of the studio's ``J Jᵀ + εI`` (after one drag step, in the
    order of its first factorisation) by :class:`~fabkit._util.supernodal.
    SupernodalPattern` in its variants, interleaved round by round in this run (median
    CPU ms of a factorisation), with the supernode counts and the back-substitution:
    the fundamental supernodes with row-by-row triangular solves (before relaxed
    amalgamation), relaxed supernodes with the same, relaxed with blocked ones (the
    default)."""
    import fabkit._util.supernodal as dch
    from fabkit.origami import DesignSolver
    kern = dch.supernodal_kernels()
    if kern is None:
        return None
    m, X = _mesh(N)
    s = DesignSolver(m, X)
    _, J = s._free_jac(s.X)
    s._new_factor(J, s._transpose(J))
    k = (N // 2) * (N + 1) + N // 2
    dx0 = np.zeros_like(X)
    dx0[k] = 0.0005 * float(np.linalg.norm(np.ptp(X, axis=0))) * _direction()
    s.step(dx0)
    _, J = s._free_jac(s.X)
    pat = s._pattern
    assert pat is not None and pat.q is not None
    data = pat.values(J, s._transpose(J))[pat.perm]
    data[pat.p_diag] += 1e-10 * data[pat.p_diag].mean()  # DesignSolver's regularisation
    plain = dch.SupernodalPattern(pat.p_indptr, pat.p_indices, kern, relax=False)
    relaxed = dch.SupernodalPattern(pat.p_indptr, pat.p_indices, kern)
    block = dch._BLOCK
    variants = {"fundamental supernodes, row-by-row trsm (before)": (plain, 1 << 30),
                "relaxed supernodes, row-by-row trsm": (relaxed, 1 << 30),
                f"relaxed supernodes, trsm in blocks of {block} (default)": (relaxed, block)}
    times: dict[str, list[float]] = {name: [] for name in variants}
    b = np.random.default_rng(0).standard_normal(plain.n)
    try:
        for _ in range(rounds):
            for name, (p, blk) in variants.items():
                dch._BLOCK = blk
                c = time.process_time()
                for _ in range(reps):
                    f = p.factor(data)
                times[name].append((time.process_time() - c) / reps)
    finally:
        dch._BLOCK = block
    out = {}
    for name, (p, _blk) in variants.items():
        f = p.factor(data)
        assert f is not None
        c = time.process_time()
        for _ in range(20):
            f.solve(b)
        sw = np.diff(p.sf)
        out[name] = {"factor": float(np.median(times[name])),
                     "solve": (time.process_time() - c) / 20,
                     "supernodes": float(len(sw)), "single": float(np.sum(sw == 1)),
                     "stored": float(p.nnz_stored), "fill": float(p.nnz_l)}
    return out


def bench_dense(N: int, tol: float = 1e-10) -> dict[str, float]:
    """One drag update the naive way: dense pinv projection + pinv Newton."""
    from fabkit.origami import DesignTopology
    from fabkit.origami.design import DesignConstraints
    m, X = _mesh(N)
    from fabkit.origami.cylinders import _topology_of
    topo: DesignTopology = _topology_of(m)[0]
    dc = DesignConstraints(topo)
    k = (N // 2) * (N + 1) + N // 2
    dx0 = np.zeros_like(X)
    dx0[k] = 0.0005 * float(np.linalg.norm(np.ptp(X, axis=0))) * _direction()
    w, c = time.perf_counter(), time.process_time()
    J = dc.jacobian(X).toarray()
    Jp = np.linalg.pinv(J)
    dx = dx0.ravel() - Jp @ (J @ dx0.ravel())
    x = X.ravel() + dx
    for _ in range(30):
        r, Jk = dc.evaluate(x.reshape(-1, 3))
        if np.abs(r).max() <= tol:
            break
        x = x - np.linalg.pinv(Jk.toarray()) @ r
    return {"wall": time.perf_counter() - w, "cpu": time.process_time() - c,
            "residual": float(np.abs(dc.residual(x.reshape(-1, 3))).max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=32, help="facets per side (default 32)")
    ap.add_argument("--updates", type=int, default=40)
    ap.add_argument("--no-dense", action="store_true", help="skip the dense pinv peer")
    ap.add_argument("--no-http", action="store_true", help="skip the HTTP (server) rows")
    a = ap.parse_args()
    N = a.n
    print(f"Miura {N}×{N} facets, {(N + 1) ** 2} vertices; median of {a.updates} drag updates")
    rows = []
    for name, (t, res) in [("DesignSolver step (Eq. 9, follow=False)",
                            bench_solver(N, a.updates, False)),
                           ("DesignSolver follow (least-norm tracking)",
                            bench_solver(N, a.updates, True))]:
        rows.append((name, t, res))
    for name, (t, res) in bench_sessions(N, a.updates, VARIANTS).items():
        rows.append((f"studio: {name}", t, res))
    web = None if a.no_http else bench_http(N, a.updates)
    if web is not None:
        rows.append(("POST /api/drag (server cpu; wall at client)", *web))
    dense = None if a.no_dense else bench_dense(N)
    head = "update (studio rows: StudioSession.drag + JSON)"
    print(f"{head:50s} {'ms wall':>8s} {'ms cpu':>8s} {'upd/s cpu':>9s} {'|c|':>9s}"
          + ("  vs dense pinv (cpu)" if dense else ""))
    for name, t, res in rows:
        line = (f"{name:50s} {1e3 * t['wall']:8.1f} {1e3 * t['cpu']:8.1f} "
                f"{1.0 / max(t['cpu'], 1e-9):9.1f} {res:9.1e}")
        if dense:
            line += f"  {dense['cpu'] / max(t['cpu'], 1e-9):8.1f}× faster"
        print(line)
    if dense:
        print(f"{'dense pinv peer (one update)':50s} {1e3 * dense['wall']:8.1f} "
              f"{1e3 * dense['cpu']:8.1f} {1.0 / dense['cpu']:9.2f} {dense['residual']:9.1e}")
    prof = profile_session(N, a.updates)
    if prof is not None:
        print(f"\none studio update (the defaults), cProfile ({prof['total']:.1f} ms cpu per "
              "update profiled):")
        print(f"  Eq. 9 solve (project, incl. a fresh factor)      {prof['project']:6.1f} ms  "
              f"({prof['pcg_it']:.1f} PCG iterations)")
        print(f"  Newton correction (_advance, chord iterations)   {prof['newton']:6.1f} ms  "
              f"({prof['newton_it']:.1f} iterations)")
        print(f"    of both: factorisations of J Jᵀ                {prof['factor']:6.1f} ms  "
              f"({prof['factorizations']:.2f} per update)")
        print(f"    of both: back-substitutions (LU / Cholesky)    {prof['lu_solve']:6.1f} ms  "
              f"({prof['n_lu']:.1f} per update)")
        print(f"    of both: c(x) / Jacobian values (kernel)       {prof['eval']:6.1f} ms  "
              f"({prof['n_eval']:.1f} per update)")
        print(f"  light state + JSON of the reply (f32 vertices)   {prof['json']:6.1f} ms")
    fac = bench_factor(N)
    if fac is not None:
        print("\nfactorisation of J Jᵀ + εI (after one drag step; median cpu, interleaved):")
        for name, t in fac.items():
            print(f"  {name:52s} {1e3 * t['factor']:6.2f} ms  solve {1e3 * t['solve']:5.2f} ms  "
                  f"{t['supernodes']:4.0f} supernodes ({t['single']:.0f} of one column), "
                  f"{t['stored'] / t['fill'] - 1:5.1%} explicit zeros")
    step = rows[0][1]["cpu"]
    print("studio update / DesignSolver.step (cpu, same run): " + ", ".join(
        f"{name} {t['cpu'] / step:.2f}" for name, t, _ in rows[2:]))
    print("goal: >= 30 updates/s (<= 33 ms) at 32×32 end to end; the step row moves the "
          "vertex by its Eq. 9 share of the cursor move only (~4 % here), the studio rows by "
          "the whole cursor move")


if __name__ == "__main__":
    main()
