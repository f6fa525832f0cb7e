"""The C core on a microcontroller: Cortex-M4F float build, no heap, no stdio, no mutable globals,
single-precision math on the per-sample path; the example firmware (examples/embedded) links bare
metal and, built for the host, converges on its simulated sensor.

The cross-compiler tests are skipped without arm-none-eabi-gcc (Debian: apt-get install
gcc-arm-none-eabi libnewlib-arm-none-eabi; .ci/run installs them). Flags and helpers are those of
bench/embedded_size.py, which produces bench/embedded.md.
"""

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "embedded"

_spec = importlib.util.spec_from_file_location("coahrs_embedded_size", ROOT / "bench" / "embedded_size.py")
es = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(es)


def _have_newlib():
    gcc = es.tool("gcc")
    if gcc is None:
        return False
    lib = subprocess.run([gcc, *es.TARGET_FLAGS, "-print-file-name=libc_nano.a"], capture_output=True, text=True)
    return lib.returncode == 0 and Path(lib.stdout.strip()).is_file()


needs_cross = pytest.mark.skipif(
    not (es.have_cross() and _have_newlib()),
    reason="arm-none-eabi-gcc/binutils/newlib not installed "
           "(Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi; .ci/run installs them)")

HOST_CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")

# Forbidden references: the list of core/tests/check_symbols.cmake (the host's no-heap test),
# plus newlib's reentrant and integer-only variants and the syscalls behind them.
_cmake = (ROOT / "core" / "tests" / "check_symbols.cmake").read_text()
FORBIDDEN = set(re.search(r"set\(_forbidden(.*?)\)", _cmake, re.S).group(1).split()) | {
    "_malloc_r", "_calloc_r", "_realloc_r", "_free_r", "_sbrk", "_sbrk_r", "sbrk",
    "iprintf", "fiprintf", "siprintf", "sniprintf", "_printf_r", "_fprintf_r", "_sprintf_r", "_snprintf_r",
    "_vfprintf_r", "_puts_r", "_write", "_write_r", "_read", "_open", "_close", "_lseek", "_fstat", "_isatty",
    "scanf", "sscanf", "fgets", "getchar", "fputs", "fread", "fclose", "_exit", "_kill", "_getpid"}
assert {"malloc", "free", "printf", "fprintf", "puts", "sprintf", "snprintf"} <= FORBIDDEN

# Called once per coahrs_observer_init / set_params (coahrs_joint_heading_init / coahrs_chain_init /
# coahrs_hinge_axes_init), not per sample: parameter validation, whose result (CoahrsParamCheck) is
# double by API (and the functions it may be inlined into).
INIT_ONLY_DOUBLE = {"coahrs_params_check", "rotation_defect", "check_range", "coahrs_observer_set_params",
                    "coahrs_observer_init", "coahrs_joint_params_check", "check_ranges", "in_range", "check_fail",
                    "coahrs_joint_heading_init", "coahrs_chain_init", "coahrs_hinge_axes_params_check",
                    "coahrs_hinge_axes_init", "coahrs_two_dof_axes_params_check", "coahrs_two_dof_axes_init",
                    "coahrs_check_ranges"}
FLOAT_LIBM = {"sqrtf", "sinf", "cosf", "tanf", "asinf", "acosf", "atanf", "atan2f", "expf", "logf", "powf",
              "fabsf", "floorf", "ceilf", "fmodf", "hypotf"}
LIBC_MEM = {"memcpy", "memset", "memmove"}


@pytest.fixture(scope="module")
def core(tmp_path_factory):
    """The core compiled for the Cortex-M4F (float, -Os, the core's warning set)."""
    out = tmp_path_factory.mktemp("m4f")
    objs = es.compile_core(out, extra=es.WARNING_FLAGS)
    return {"dir": out, "objects": {name: obj for name, (obj, _) in objs.items()},
            "warnings": "".join(w for _, w in objs.values())}


@needs_cross
def test_core_compiles_for_cortex_m4f_hard_float_without_double_promotion(core):
    assert set(core["objects"]) == {p.name for p in es.core_sources()}
    bad = [l for l in core["warnings"].splitlines() if "-Wdouble-promotion" in l or "-Wfloat-conversion" in l]
    assert not bad, "implicit float/double conversions in the float build:\n" + "\n".join(bad)
    readelf = es.tool("readelf")
    if readelf:
        for obj in core["objects"].values():
            attrs = subprocess.run([readelf, "-A", str(obj)], capture_output=True, text=True).stdout
            assert "Tag_CPU_name: \"Cortex-M4\"" in attrs or "Tag_CPU_arch: v7E-M" in attrs, attrs
            assert "Tag_ABI_VFP_args: VFP registers" in attrs, f"{obj.name}: not hard-float ABI\n{attrs}"


@needs_cross
def test_core_references_no_heap_no_stdio_and_only_libm_and_mem_functions(core):
    defined, undefined = set(), set()
    for obj in core["objects"].values():
        defined |= set(es.defined_symbols(obj))
        undefined |= es.undefined_symbols(obj)
    assert "coahrs_observer_update" in defined and "coahrs_lma_step" in defined
    assert not (undefined & FORBIDDEN), f"forbidden references: {sorted(undefined & FORBIDDEN)}"
    external = undefined - defined
    unexpected = {s for s in external
                  if not (s in LIBC_MEM or s in FLOAT_LIBM or s.startswith("__aeabi_") or es.is_double_routine(s))}
    assert not unexpected, f"the core needs more than libm and memcpy/memset: {sorted(unexpected)}"
    assert "sqrtf" in external or any("vsqrt" in subprocess.run(
        [es.tool("objdump"), "-d", str(obj)], capture_output=True, text=True).stdout for obj in core["objects"].values())


@needs_cross
def test_core_has_no_mutable_global_state(core):
    for name, obj in core["objects"].items():
        sizes = es.section_sizes(obj)
        assert sizes["data"] == 0 and sizes["bss"] == 0, f"{name}: .data {sizes['data']} B, .bss {sizes['bss']} B"
        writable = {s: t for s, (t, _) in es.defined_symbols(obj).items() if t in "DdBbCcGgSs"}
        assert not writable, f"{name}: writable globals {writable}"
        assert sizes["text"] > 0
    # Only const tables are data: the two default parameter sets are read-only.
    syms = es.defined_symbols(core["objects"]["params.c"])
    for table in ("coahrs_params_default", "coahrs_params_extended_default"):
        assert syms[table][0] == "R", (table, syms[table])


@needs_cross
def test_float_build_per_sample_path_is_single_precision(core):
    doubles = {}
    for obj in core["objects"].values():
        for fn, called in es.calls_by_function(obj).items():
            hits = {c for c in called if es.is_double_routine(c)}
            if hits:
                doubles[fn] = hits
    assert "coahrs_observer_update" in {fn for obj in core["objects"].values() for fn in es.calls_by_function(obj)}
    per_sample = {fn: hits for fn, hits in doubles.items()
                  if fn not in INIT_ONLY_DOUBLE and fn != "coahrs_observer_diagnostics"}
    assert not per_sample, f"double-precision (soft-float) calls in the float build: {per_sample}"


@needs_cross
def test_float_diagnostics_is_single_precision(core):
    calls = es.calls_by_function(core["objects"]["observer.c"])
    hits = {c for c in calls.get("coahrs_observer_diagnostics", ()) if es.is_double_routine(c)}
    assert not hits, f"coahrs_observer_diagnostics calls {sorted(hits)}"


@needs_cross
def test_example_firmware_links_bare_metal_without_heap_or_stdio(core, tmp_path):
    elf, _ = es.link_firmware(tmp_path, core_objects=core["objects"].values())
    syms = es.defined_symbols(elf)
    assert not (set(syms) & FORBIDDEN), f"linked in: {sorted(set(syms) & FORBIDDEN)}"
    assert "coahrs_observer_update" in syms and "Reset_Handler" in syms
    sizes = es.section_sizes(elf)
    assert 0 < sizes["text"] < 64 * 1024, sizes
    # The static observer in .bss is exactly sizeof(CoahrsObserver) of the float build.
    structs = es.struct_sizes(tmp_path, es.tool("gcc"), es.TARGET_FLAGS, es.tool("nm"))
    assert syms["g_ahrs"] == ("b", structs["CoahrsObserver"])
    assert structs["CoahrsObserver"] == structs["CoahrsParams"] + structs["CoahrsCoeffs"] + structs["CoahrsState"]
    # The chain holds COAHRS_CHAIN_MAX_SENSORS observers and joints, in use or not.
    n_max = structs["COAHRS_CHAIN_MAX_SENSORS"]
    assert n_max >= 1
    assert structs["CoahrsChain"] >= n_max * (structs["CoahrsObserver"] + structs["CoahrsJointHeading"])


@needs_cross
@pytest.mark.parametrize("canary, missing", [
    ("#include <stdlib.h>\nvoid *volatile coahrs_canary_p;\n"
     "void coahrs_canary(void) { coahrs_canary_p = malloc(8); }\n", "_sbrk"),
    ("#include <stdio.h>\nvoid coahrs_canary(void) { printf(\"%d\", 1); }\n", "_write"),
], ids=["malloc", "printf"])
def test_firmware_link_rejects_heap_and_stdio(core, tmp_path, canary, missing):
    """The bare-metal link is the check: a heap or stdio user does not link (no syscalls)."""
    src = tmp_path / "canary.c"
    src.write_text("void coahrs_canary(void);\n" + canary)
    with pytest.raises(RuntimeError, match=f"undefined reference to `{missing}'"):
        es.link_firmware(tmp_path, core_objects=core["objects"].values(), extra_sources=[src],
                         extra_link=["-Wl,-u,coahrs_canary"])


@needs_cross
def test_size_report_regenerates():
    report = es.render(es.measure())
    for heading in ("## Code size per object", "## State size", "## Stack", "## Example firmware",
                    "## Double precision in the float build"):
        assert heading in report
    m = re.search(r"\| `CoahrsObserver` \| (\d+) \| (\d+) \|", report)
    assert m and 0 < int(m.group(1)) < int(m.group(2)), "float observer smaller than the double one"
    for name in es.STRUCTS:
        assert f"| `{name}` |" in report, name
    for root in es.STACK_ROOTS:
        assert re.search(rf"\| `{root}` \| \*\*\d+\*\* \|", report), root
    assert re.search(r"`COAHRS_CHAIN_MAX_SENSORS` = \d+", report)
    assert (ROOT / "bench" / "embedded.md").is_file()


@pytest.mark.skipif(HOST_CC is None, reason="no host C compiler (cc)")
@pytest.mark.parametrize("precision", ["double", "float"])
def test_example_runs_on_host_and_converges(tmp_path, precision):
    defines = ["-DCOAHRS_EXAMPLE_PRINT"] + (["-DCOAHRS_USE_FLOAT"] if precision == "float" else [])
    inc = f"-I{ROOT / 'core' / 'include'}"
    strict = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wdouble-promotion", "-Wconversion",
              "-Wstrict-prototypes", "-Wmissing-prototypes", "-Werror"]
    objs = []
    # The example itself must stay warning-free; the core is checked by its own (CMake) tests.
    for src, flags in [(EXAMPLE / "main.c", strict)] + [(s, []) for s in es.core_sources()]:
        obj = tmp_path / (src.stem + ".o")
        cc = subprocess.run([HOST_CC, "-std=c99", "-O2", *flags, *defines, inc, "-c", str(src), "-o", str(obj)],
                            capture_output=True, text=True)
        assert cc.returncode == 0, f"{src.name}:\n{cc.stderr}"
        objs.append(str(obj))
    exe = tmp_path / "example"
    libm = [] if sys.platform in ("darwin", "win32") else ["-lm"]
    ld = subprocess.run([HOST_CC, *objs, *libm, "-o", str(exe)], capture_output=True, text=True)
    assert ld.returncode == 0, ld.stderr
    proc = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    out = dict(line.split(" ", 1) for line in proc.stdout.splitlines() if " " in line)
    assert proc.returncode == 0, proc.stdout
    assert "OK" in proc.stdout.splitlines()
    assert out["precision"] == precision
    quat = [float(x) for x in out["quat"].split()]
    assert abs(sum(x * x for x in quat) ** 0.5 - 1.0) < 1e-6  # printed with 7 decimals
    assert abs(float(out["quat_norm"]) - 1.0) < (1e-6 if precision == "float" else 2e-9)
    # Static board, gyro bias (0.3, -0.2, 0.4) deg/s: attitude and bias converge within 60 s.
    assert float(out["attitude_error_deg"]) < 0.25
    assert float(out["bias_error_dps"]) < 0.02
    assert int(out["rest_samples"]) > 5000  # rest detected for most of the 6000 samples
    assert not int(out["last_flags"], 16) & (1 << 6)  # not COAHRS_FLAG_UNINITIALISED
