"""libxhap (the C library): its receiver equals Restorer.step on every tick of a recorded
session with bursts, for every model it runs (through the replay program); its coded-stream
decoder equals CodedReceiver; the bundle format round-trips and every corruption is refused
with a message (a fuzz under AddressSanitizer and UBSan); the CMake build installs a library
that find_package and pkg-config consumers link; the examples compile and run."""

import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from xhap.errors import XhapError
from xhap.estimators import load
from xhap.realtime import Restorer, libxhap, native
from xhap.realtime.bundle import decode, encode, from_receiver, is_xhap, read_bundle, write_bundle
from xhap.traces.formats import load_csv, save_csv

# skip only where no C compiler exists at all; a build that fails must fail these tests
needs_cc = pytest.mark.skipif(not native.has_compiler(), reason="no C compiler on this machine")
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")

ROOT = os.path.join(os.path.dirname(__file__), "..")
MODELS = ["zoh", "linear", "ridge", "kalman", "xhap"]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A recorded 4 s session (as the CSV a user has; the forces read back as the C reader
    reads them) and a loss mask with bursts of 1-40 ticks, some before the window fills."""
    from xhap.traces.simulator import simulate

    d = tmp_path_factory.mktemp("session")
    path = save_csv(simulate("rb_inter", 0, 7).slice(0, 4000), d / "trace.csv")
    tr = load_csv(path)
    rng = np.random.default_rng(1)
    lost = np.zeros(len(tr), bool)
    for s in rng.choice(len(tr) - 60, 50, replace=False):
        lost[s:s + rng.integers(1, 41)] = True
    lost[3:8] = True
    mask = d / "mask.txt"
    np.savetxt(mask, lost.astype(int), fmt="%d")
    return tr, path, lost, mask


def _reference(est, tr, lost, window=None, torch=False):
    """Restorer.step over the session; xhap through the native kernel (the C library's own,
    for bit-for-bit equality), or with ``torch`` through PyTorch (the default backend)."""
    if is_xhap(est) and not torch:
        est = native.NativeXHap.from_estimator(est)
    r = Restorer(est, window)
    return np.array([r.step(None if lost[i] else tr.force[i], tr.operator[i])
                     for i in range(len(tr))])


def _estimators():
    from test_native import _random_xhap, _ridge_xhap

    yield from ((m, load(m)) for m in MODELS)
    yield "xhap-absolute", _random_xhap(5)
    yield "xhap-ridge-base", _ridge_xhap(6)


@needs_cc
@pytest.mark.parametrize("name,est", list(_estimators()), ids=lambda v: v if isinstance(v, str)
                         else "")
@pytest.mark.slow
def test_step_equals_restorer_on_every_tick(name, est, session, tmp_path):
    tr, trace, lost, mask = session
    b = write_bundle(est, tmp_path / "m.bundle")
    ref = _reference(est, tr, lost, None if getattr(est, "window", None) else 20)
    got, summary = libxhap.replay(b, trace, "--mask", str(mask))
    assert summary["ticks"] == len(tr) and summary["lost"] == int(lost.sum())
    assert np.abs(got - ref).max() <= 1e-5                      # the goal
    assert np.array_equal(got, ref)                             # and in fact bit for bit
    if is_xhap(est):    # and against the default (PyTorch) backend: the goal, to rounding
        ref_t = _reference(est, tr, lost, torch=True)
        assert np.abs(got - ref_t).max() <= 1e-5 * max(1.0, np.abs(ref_t).max())
    again, s2 = libxhap.replay(b, trace, "--mask", str(mask), "--prepare")
    # speculation changes nothing; on a ridge base the split sums the ridge's float64 terms
    # in another order (as NativeXHap's split does), so only to the rounding
    assert np.abs(again - ref).max() <= 1e-5
    assert name == "xhap-ridge-base" or np.array_equal(again, ref)
    assert (s2["prepare_next"]["n"] > 0) == name.startswith("xhap")


@needs_cc
def test_ctypes_receiver_counters_reset_and_bad_input(session, tmp_path):
    tr, _, lost, _ = session
    b = write_bundle(load("ridge"), tmp_path / "ridge.bundle")
    r = libxhap.CReceiver(b)
    info = r.info()
    assert (info["model"], info["window"], info["n_params"]) == ("ridge", 20, 183 * 3 + 3)
    assert info["dataset"] == load("ridge").manifest["dataset"]
    out = [r.step(None if lost[i] else tr.force[i], tr.operator[i]) for i in range(300)]
    info = r.info()
    assert info["received"] == (~lost[:300]).sum()
    assert info["zeros"] == lost[:20].sum() and info["estimated"] == lost[20:300].sum()
    assert np.array_equal(out, _reference(load("ridge"), tr.slice(0, 300), lost[:300]))
    r.reset()
    assert r.info()["received"] == 0
    assert np.array_equal(r.step(None, tr.operator[0]), np.zeros(3))   # empty window: zero
    with pytest.raises(XhapError, match="returned -1"):
        r.step(None, [np.nan, 0, 0, 0, 0, 0])                          # a local state: refused
    assert r.info()["zeros"] == 1                                       # nothing changed
    # a force from the network that is not physical is taken as lost, never rendered
    for bad in ([np.nan, 0, 0], [0, np.inf, 0], [0, 0, 100.5], [-1e308, 0, 0]):
        assert np.array_equal(r.step(bad, tr.operator[1]), np.zeros(3))
    assert (r.info()["rejected"], r.info()["zeros"]) == (4, 5)
    r.set_max_force(200.0)
    assert np.array_equal(r.step([0, 0, 100.5], tr.operator[1]), np.float32([0, 0, 100.5]))
    with pytest.raises(XhapError, match="max force"):
        r.set_max_force(float("nan"))
    assert not r.prepare_next()                                         # ridge: no split


@pytest.mark.slow
@needs_cc
def test_open_refuses_special_files_without_blocking(tmp_path):
    """A FIFO, a folder and a device are refused at once (opening a FIFO for reading waits for
    a writer: the type is checked on a descriptor opened without blocking)."""
    import os
    import threading

    fifo = tmp_path / "fifo.bundle"
    os.mkfifo(fifo)
    for path in (fifo, tmp_path, "/dev/zero"):
        res = {}

        def open_it(p=path, res=res):
            try:
                libxhap.CReceiver(p)
            except XhapError as exc:
                res["error"] = str(exc)

        th = threading.Thread(target=open_it, daemon=True)
        th.start()
        th.join(10)
        assert not th.is_alive(), f"xhap_open blocked on {path}"
        assert "not a regular file" in res["error"], res


@needs_cc
def test_decoder_equals_coded_receiver(session, tmp_path):
    """The coded stream's decoder displays what xhap.codec's receiver displays, tick by tick,
    for plain deadband and for predictive coding with another restorer, under losses."""
    from xhap.codec.stream import code

    tr, _, lost, _ = session
    F, O = tr.force[None].astype(np.float32), tr.operator[None].astype(np.float32)
    drop = np.zeros((1, len(tr)), bool)
    drop[0, np.random.default_rng(2).random(len(tr)) < 0.5] = True
    ways = {"gap": False, "overdue": False}
    for pred, rest, beat in (("zoh", None, 20), ("ridge", "kalman", 5)):
        p = load(pred)
        c = code(F, O, p, 20, 0.1, 0.02, beat, drop, load(rest) if rest else None)
        assert c.restoring.any()
        ways["gap"] |= bool((c.detected & c.arrived).any())       # seen at an arrival
        ways["overdue"] |= bool((c.detected & ~c.arrived).any())  # a keep-alive missed
        csv = _coded_csv(tr, c, tmp_path / f"coded-{pred}.csv")
        args = ["--decoder", str(beat)]
        if rest:
            args += ["--restorer", str(write_bundle(load(rest), tmp_path / f"{rest}.bundle"))]
        got, _ = libxhap.replay(write_bundle(p, tmp_path / f"{pred}.bundle"), csv, *args)
        assert np.array_equal(got, c.displayed[0]), pred
    assert ways == {"gap": True, "overdue": True}                 # both detections exercised


@needs_cc
def test_hand_over_in_c_equals_python(session, tmp_path):
    """The receiver and the decoder hand over as the Python paths do, bit for bit: the bundle
    carries the choice (here set by hand), xhap_set_handover overrides it, and deep into a
    burst with n = 0, m = 0 the display is the last force received."""
    from xhap.codec.stream import code
    from xhap.handover import NONE, Handover

    tr, _, lost, _ = session
    for ho in (Handover(3, 5), Handover(0, 0), Handover(7, 0)):
        est = load("ridge")
        est.handover = ho
        r = libxhap.CReceiver(encode(from_receiver(est)))
        assert (r.info()["handover_n"], r.info()["handover_m"]) == (ho.n, ho.m)
        got = np.array([r.step(None if lost[i] else tr.force[i], tr.operator[i])
                        for i in range(len(tr))])
        assert np.array_equal(got, _reference(est, tr, lost)), ho
        est.handover = NONE
        r.reset()
        r.set_handover(None)
        got = np.array([r.step(None if lost[i] else tr.force[i], tr.operator[i])
                        for i in range(len(tr))])
        assert np.array_equal(got, _reference(est, tr, lost)), ho
    s = np.flatnonzero(lost[1:] & ~lost[:-1])[-1]            # the last burst's start
    deep = np.flatnonzero(~lost[s + 1:])[0]                  # its length
    est.handover = Handover(0, 0)
    r = libxhap.CReceiver(encode(from_receiver(est)))
    got = [r.step(None if lost[i] else tr.force[i], tr.operator[i]) for i in range(len(tr))]
    assert deep > 1 and np.array_equal(got[s + deep], np.float32(tr.force[s]))
    # the decoder: predictive coding with a restorer that hands over after 2
    F, O = tr.force[None].astype(np.float32), tr.operator[None].astype(np.float32)
    drop = np.zeros((1, len(tr)), bool)
    drop[0, np.random.default_rng(5).random(len(tr)) < 0.5] = True
    rest = load("kalman")
    rest.handover = Handover(2, 3)
    c = code(F, O, load("ridge"), 20, 0.1, 0.02, 5, drop, rest)
    plain = code(F, O, load("ridge"), 20, 0.1, 0.02, 5, drop, load("kalman"))
    assert not np.array_equal(c.displayed, plain.displayed)     # the hand-over shows
    csv = _coded_csv(tr, c, tmp_path / "coded.csv")
    got, _ = libxhap.replay(write_bundle(load("ridge"), tmp_path / "ridge.bundle"), csv,
                            "--decoder", "5", "--restorer",
                            str(write_bundle(rest, tmp_path / "kalman.bundle")))
    assert np.array_equal(got, c.displayed[0])


def test_bundle_round_trip(tmp_path):
    """The format itself (no compiler needed)."""
    for m in MODELS:
        b = from_receiver(load(m))
        back = decode(encode(b))
        assert (back.model, back.window, back.output, back.base) == (b.model, b.window,
                                                                     b.output, b.base)
        assert set(back.tensors) == set(b.tensors)
        for k, v in b.tensors.items():
            assert back.tensors[k].dtype == v.dtype and np.array_equal(back.tensors[k], v)
    raw = encode(from_receiver(load("xhap")))
    import struct
    import zlib

    assert raw[:8] == b"XHAPBNDL" and struct.unpack("<I", raw[-4:])[0] == zlib.crc32(raw[:-4])
    assert struct.unpack_from("<Q", raw, 16)[0] == len(raw)
    n = struct.unpack_from("<I", raw, 60)[0]
    assert all(struct.unpack_from("<Q", raw, 256 + 96 * i + 72)[0] % 64 == 0 for i in range(n))
    assert read_bundle(write_bundle(load("kalman"), tmp_path / "k.bundle")).manifest[
        "model"] == "kalman"
    with pytest.raises(XhapError, match="tcn is not one of them"):
        from_receiver(load("tcn"))


@needs_cc
def test_the_c_reader_refuses_each_corruption_with_its_message(tmp_path):
    ok = encode(from_receiver(load("ridge")))
    cases = {"truncated": ok[:-100], "checksum mismatch": ok[:300] + bytes([ok[300] ^ 1])
             + ok[301:], "not an xhap bundle": b"PK\x03\x04" + ok[4:]}
    b = from_receiver(load("ridge"))
    b.model = "tcn"
    cases["'tcn' is not in libxhap"] = encode(b)
    b = from_receiver(load("ridge"))
    b.tensors["W"] = b.tensors["W"][:10]
    cases["tensor 'W' is float64 [10, 3], expected float64 [183, 3]"] = encode(b)
    b = from_receiver(load("ridge"))
    b.tensors["W"] = b.tensors["W"].copy()
    b.tensors["W"][5, 1] = np.nan                 # a valid checksum over a non-finite weight
    cases["W[16] is not finite"] = encode(b)
    b = from_receiver(load("xhap"))
    b.norm = b.norm.copy()
    b.norm[14] = 0.0                               # an operator std of zero
    cases["normaliser std is not positive"] = encode(b)
    for bad in ([-2.0, 0.0], [1.5, 0.0], [3.0, np.nan]):
        b = from_receiver(load("ridge"))
        b.tensors["handover"] = np.array(bad, "<f8")
        cases[f"hand-over ({bad[0]:g}, {bad[1]:g}) is not two whole"] = encode(b)
    for want, data in cases.items():
        with pytest.raises(XhapError, match=want.replace("[", r"\[").replace("]", r"\]")
                           .replace("(", r"\(").replace(")", r"\)")):
            libxhap.CReceiver(data)
    with pytest.raises(XhapError, match="No such file"):
        libxhap.CReceiver(tmp_path / "none.bundle")


@pytest.mark.slow
@needs_cc
def test_export_command(tmp_path):
    def run(*a):
        return subprocess.run([sys.executable, "-m", "xhap", "export", "--format", "c", *a],
                              capture_output=True, text=True)

    out = tmp_path / "b"
    r = run("--model", "kalman", "--out", str(out))
    assert r.returncode == 2 and "no such folder" in r.stderr and not out.exists()
    r = run("--model", "kalman", "--out", str(out), "--parents")
    assert r.returncode == 0 and (out / "kalman.bundle").exists()
    before = (out / "kalman.bundle").read_bytes()
    r = run("--model", "kalman", "--out", str(out))
    assert r.returncode == 2 and "exists" in r.stderr and len(r.stderr.splitlines()) == 1
    assert (out / "kalman.bundle").read_bytes() == before
    r = run("--model", "convlstmtran", "--out", str(out))
    assert r.returncode == 2 and "not 'convlstmtran'" in r.stderr and "Traceback" not in r.stderr
    assert libxhap.CReceiver(out / "kalman.bundle").info()["model"] == "kalman"


def _sanitizers_present(tmp) -> bool:
    src = tmp / "asan_probe.c"
    src.write_text("int main(void) { return 0; }\n")
    cc = os.environ.get("CC") or "cc"
    r = subprocess.run([cc, "-fsanitize=address,undefined", str(src), "-o", str(tmp / "probe")],
                       capture_output=True)
    return r.returncode == 0


@pytest.mark.slow
@needs_cc
def test_fuzz_and_replay_under_sanitizers(session, tmp_path):
    if not _sanitizers_present(tmp_path):
        if IN_CI:
            pytest.fail("the compiler has no AddressSanitizer/UBSan runtime in CI")
        pytest.skip("the compiler has no AddressSanitizer/UBSan runtime")
    tr, trace, lost, mask = session
    fuzz = libxhap.build("fuzz", sanitize=True)
    for m in MODELS:
        b = write_bundle(load(m), tmp_path / f"{m}.bundle")
        r = subprocess.run([str(fuzz), str(b), "200"], capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        counts = json.loads(r.stdout)
        assert counts["without_message"] == 0 and counts["refused"] > 1000, counts
        assert counts["checksum"] >= 150                   # random flips: the CRC catches them
        assert counts["nonfinite_opened"] == 0             # NaN/inf weights: all refused
    exe = libxhap.build("replay", sanitize=True)
    b = write_bundle(load("xhap"), tmp_path / "x.bundle")
    got, _ = libxhap.replay(b, trace, "--mask", str(mask), "--prepare", exe=exe)
    assert np.abs(got - _reference(load("xhap"), tr, lost)).max() <= 1e-5
    for m in ("zoh", "linear", "ridge", "kalman"):                # the classical models too
        b = write_bundle(load(m), tmp_path / f"{m}.bundle")
        got, _ = libxhap.replay(b, trace, "--mask", str(mask), exe=exe)
        assert np.array_equal(got, _reference(load(m), tr, lost, 20)), m
    # and the decoder, on a lossy predictive stream with another restorer
    from xhap.codec.stream import code

    F, O = tr.force[None].astype(np.float32), tr.operator[None].astype(np.float32)
    drop = np.random.default_rng(4).random((1, len(tr))) < 0.3
    c = code(F, O, load("ridge"), 20, 0.1, 0.02, 5, drop, load("kalman"))
    csv = _coded_csv(tr, c, tmp_path / "coded.csv")
    got, _ = libxhap.replay(tmp_path / "ridge.bundle", csv, "--decoder", "5", "--restorer",
                            str(tmp_path / "kalman.bundle"), exe=exe)
    assert np.array_equal(got, c.displayed[0])


def _coded_csv(tr, c, path):
    """A coded stream as the replay program reads it: the trace plus what arrived, the packet
    numbers and the keep-alive flags."""
    cols = np.column_stack([tr.t, tr.pos, tr.vel, tr.force, c.arrived[0],
                            np.cumsum(c.sent[0]) - 1, c.keepalive[0]])
    header = ("t_s,pos_x_m,pos_y_m,pos_z_m,vel_x_mps,vel_y_mps,vel_z_mps,force_x_n,"
              "force_y_n,force_z_n,arrived,packet,keepalive")
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.9g")
    return path


def _cmake():
    exe = shutil.which("cmake")
    if exe is None:
        if IN_CI:
            pytest.fail("cmake is missing in CI (it is a [dev] dependency)")
        pytest.skip("cmake is not installed")
    return exe


CONSUMER = """cmake_minimum_required(VERSION 3.16)
project(consumer C)
find_package(xhap 0.3 REQUIRED)
add_executable(consumer main.c)
target_link_libraries(consumer PRIVATE xhap::xhap)
"""

MAIN = r"""#include <stdio.h>
#include <xhap.h>
int main(int argc, char **argv) {
    xhap_error err;
    xhap_receiver *r = xhap_open(argv[1], &err);
    if (!r) { fprintf(stderr, "%s\n", err.message); return 1; }
    double op[6] = {0}, f[3] = {1, 2, 3}, out[3];
    for (int t = 0; t < 30; t++) xhap_step(r, t < 25 ? f : NULL, op, out);
    xhap_info_t info;
    xhap_info(r, &info);
    printf("%s %s %.3f %llu\n", xhap_version(), info.model, out[2],
           (unsigned long long)info.estimated);
    xhap_close(r);
    return 0;
}
"""


@pytest.mark.slow
@needs_cc
def test_cmake_build_install_consumers_and_examples(tmp_path, session):
    cmake = _cmake()
    build, prefix = tmp_path / "build", tmp_path / "prefix"

    def run(*a, **kw):
        r = subprocess.run(list(a), capture_output=True, text=True, timeout=600, **kw)
        assert r.returncode == 0, (a, r.stdout[-2000:], r.stderr[-2000:])
        return r

    # configured for one prefix, installed to another (as `cmake --install --prefix` users do)
    run(cmake, "-S", os.path.join(ROOT, "native"), "-B", str(build),
        f"-DCMAKE_INSTALL_PREFIX={tmp_path / 'elsewhere'}")
    run(cmake, "--build", str(build), "-j2")
    run(cmake, "--install", str(build), "--prefix", str(prefix))
    for f in ("include/xhap.h", "lib/libxhap.a", "lib/cmake/xhap/xhapConfig.cmake",
              "lib/pkgconfig/xhap.pc", "bin/xhap-replay"):
        assert (prefix / f).exists(), f
    lib = next((prefix / "lib").glob("libxhap.so*"), None) or next(
        (prefix / "lib").glob("libxhap*.dylib"))
    nm = shutil.which("nm")
    if nm and lib.suffix != ".dylib":                   # exactly the header's API is exported
        header = (prefix / "include" / "xhap.h").read_text()
        api = set(re.findall(r"XHAP_API[^;]*?\b(xhap_\w+)\(", header))
        rows = run(nm, "-D", "--defined-only", str(lib)).stdout.splitlines()
        exported = {r.split()[-1] for r in rows if r.split()[-2] in "TDRB"}
        linker = {"_init", "_fini", "_edata", "_end", "__bss_start"}
        assert len(api) == 16 and exported - linker == api, exported ^ api
    bundle = write_bundle(load("xhap"), tmp_path / "xhap.bundle")
    # the installed xhap-replay (the library as users build it) equals Restorer.step
    tr, trace, lost, mask = session
    for m in MODELS:
        got, _ = libxhap.replay(write_bundle(load(m), tmp_path / f"{m}.bundle"), trace,
                                "--mask", str(mask), exe=prefix / "bin" / "xhap-replay")
        assert np.abs(got - _reference(load(m), tr, lost, 20)).max() <= 1e-5, m
    # a find_package consumer
    (tmp_path / "consumer").mkdir()
    (tmp_path / "consumer" / "CMakeLists.txt").write_text(CONSUMER)
    (tmp_path / "consumer" / "main.c").write_text(MAIN)
    run(cmake, "-S", str(tmp_path / "consumer"), "-B", str(tmp_path / "cb"),
        f"-DCMAKE_PREFIX_PATH={prefix}")
    run(cmake, "--build", str(tmp_path / "cb"))
    env = {**os.environ, "LD_LIBRARY_PATH": str(prefix / "lib")}
    out = run(str(tmp_path / "cb" / "consumer"), str(bundle), env=env).stdout.split()
    assert out[:2] == ["0.3.0", "xhap"] and out[3] == "5"
    # a pkg-config consumer: the flags of the installed .pc file, from pkg-config itself where
    # it is installed, else by expanding the file's variables as pkg-config does
    pcdir = prefix / "lib" / "pkgconfig"
    if shutil.which("pkg-config"):
        flags = run("pkg-config", "--cflags", "--libs", "xhap",
                    env={**os.environ, "PKG_CONFIG_PATH": str(pcdir)}).stdout.split()
    else:
        var = {"pcfiledir": str(pcdir)}
        lines = (pcdir / "xhap.pc").read_text().splitlines()
        expand = lambda v: re.sub(r"\$\{(\w+)\}", lambda m: var[m.group(1)], v)  # noqa: E731
        for ln in lines:
            if "=" in ln and ":" not in ln.split("=")[0]:
                k, v = ln.split("=", 1)
                var[k] = expand(v)
        flags = [f for ln in lines if ln.startswith(("Cflags:", "Libs:"))
                 for f in expand(ln.split(":", 1)[1]).split()]
    assert any(os.path.samefile(f[2:], prefix / "include") for f in flags if f[:2] == "-I")
    cc = os.environ.get("CC") or "cc"
    run(cc, str(tmp_path / "consumer" / "main.c"), *flags, "-lm", "-o",
        str(tmp_path / "pc-consumer"))
    assert run(str(tmp_path / "pc-consumer"), str(bundle), env=env).stdout.split() == out
    # the examples (built against the SDK stubs) run a session with bursts
    for ex in ("xhap-example-openhaptics", "xhap-example-chai3d"):
        path = build / "examples" / ex
        if ex.endswith("chai3d") and not path.exists():
            assert shutil.which("c++") is None              # built wherever C++ exists
            continue
        res = json.loads(run(str(path), str(bundle), "500").stdout)   # 0.5 s at 1 kHz
        assert res["ticks"] == 500 and res["lost"] == 40 and res["estimated"] == 40
        assert all(np.isfinite(res["last_force_n"]))
    r = subprocess.run([str(build / "examples" / "xhap-example-openhaptics"),
                        str(tmp_path / "none.bundle")], capture_output=True, text=True)
    assert r.returncode == 1 and "No such file" in r.stderr


@pytest.mark.slow
@needs_cc
def test_bench_latency_c_backend():
    from xhap.realtime.latency_c import bench_c

    skipped = {}
    res = bench_c(["zoh", "xhap", "tcn"], calls=1500, skipped=skipped)
    assert set(res) == {"zoh/c", "xhap/c", "xhap/c-split"} and "tcn/c" in skipped
    # a pass over the 5,000-tick session loses 3 ticks every 10 from tick 10: 499 bursts of 3;
    # 1,500 calls round up to 2 whole passes
    per_pass = len(range(10, 5000, 10)) * 3
    assert per_pass == 1497
    for v in res.values():
        # every timed estimate counted; a sanity bound loose enough for a loaded machine (a
        # median of 5 ms, a p99.9 of 1 s) that a unit slip (ns read as us) breaks
        assert v["calls"] == 2 * per_pass
        assert 0 <= v["p50_us"] < 5000 and v["p999_us"] < 1e6
    assert 0 <= res["xhap/c-split"]["prepare_p50_us"] < 5000
    # the command line, as a user runs it
    r = subprocess.run([sys.executable, "-m", "xhap", "bench", "latency", "--backends", "c",
                        "--models", "zoh,ridge", "--calls", "1500", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert set(got) == {"zoh/c", "ridge/c"}
    assert all(v["calls"] == 2 * per_pass and v["p50_us"] < 5000 for v in got.values())


@pytest.mark.slow
@needs_cc
def test_udp_demo_with_the_c_operator(session):
    """xhap-operator, the operator's 1 kHz loop in C, over real sockets: every datagram
    accounted for, and what it rendered equals an offline Restorer over the same arrivals."""
    from xhap.realtime.teleop_c import demo_c

    tr, _, lost, _ = session
    drop = np.zeros(1000, bool)
    drop[np.random.default_rng(3).random(1000) < 0.1] = True
    drop[500:512] = True                                          # a burst of 12
    res = demo_c(tr, load("ridge"), 20, drop)
    assert res["online_equals_offline"] and res["sent"] == 1000
    assert res["dropped_by_emulator"] == int(drop.sum())
    assert res["lost"] >= res["dropped_by_emulator"] and res["received"] + res["lost"] == 1000
    d = res["datagrams"]
    assert d["datagrams"] == d["accepted"] + d["late"] + d["malformed"] + d["duplicate"] + \
        d["stale"] and d["malformed"] == 0
