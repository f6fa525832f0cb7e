#!/usr/bin/env python3
"""Code, data, state and stack size of the coahrs C core on a Cortex-M4F (float build, -Os).

    python3 bench/embedded_size.py            # print the report (markdown) to stdout
    python3 bench/embedded_size.py --write    # regenerate bench/embedded.md

Needs arm-none-eabi-gcc/-size/-nm (Debian: apt-get install gcc-arm-none-eabi
libnewlib-arm-none-eabi) and a host C compiler (cc) with nm. What it measures:

- every core source (core/src/*.c) compiled for the target with TARGET_FLAGS: .text, .rodata,
  .data and .bss per object (arm-none-eabi-size -A, sections summed by kind);
- sizeof of the public structs (STRUCTS: the observer's and the joint/chain ones) on the target
  (float) and on the host (double), read as the sizes of arrays `char x[sizeof(T)]` (nm -S), and
  COAHRS_CHAIN_MAX_SENSORS, which CoahrsChain's size is for;
- the stack of the core's own frames along the deepest call path from each of STACK_ROOTS
  (GCC's -fcallgraph-info=su; libm's frames not included);
- the example firmware (examples/embedded: main.c, startup_cm4.c, cortex_m4.ld) linked with
  LINK_FLAGS: no start files, newlib-nano, no syscalls, so that a heap or stdio user cannot link.

tests/test_embedded.py imports this module for the same flags and helpers.
"""

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "core"
EXAMPLE = ROOT / "examples" / "embedded"
REPORT = ROOT / "bench" / "embedded.md"

CROSS = "arm-none-eabi-"
# Cortex-M4F, single-precision hard float; the float build of the core.
TARGET_FLAGS = ["-std=c99", "-DCOAHRS_USE_FLOAT", "-Os", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
                "-mfpu=fpv4-sp-d16", "-ffunction-sections", "-fdata-sections"]
# The core's warning set (core/CMakeLists.txt) less -Werror; -Wdouble-promotion is the one that matters here.
WARNING_FLAGS = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wdouble-promotion", "-Wconversion",
                 "-Wstrict-prototypes", "-Wmissing-prototypes"]
# Bare-metal link: no crt0 (startup_cm4.c is the start-up code), newlib-nano's libc/libm, and no
# syscall stubs (no nosys.specs): malloc needs _sbrk and printf needs _write, so neither links.
LINK_FLAGS = ["-nostartfiles", "--specs=nano.specs", "-Wl,--gc-sections"]
LINK_LIBS = ["-lm"]
HOST_FLAGS = ["-std=c99", "-O2"]

STRUCTS = ("CoahrsObserver", "CoahrsParams", "CoahrsCoeffs", "CoahrsState",
           "CoahrsJointHeading", "CoahrsJointParams", "CoahrsJointState", "CoahrsChain",
           "CoahrsTwoDofAxes", "CoahrsTwoDofAxesState")
# The one-call-per-sample entry points whose stack is reported (coahrs_chain_update_fitting: a
# chain's step with its 2-DoF axes fits, the fit itself included on the samples where one is due).
STACK_ROOTS = ("coahrs_observer_update", "coahrs_chain_update", "coahrs_chain_update_fitting")

# chain.h includes observer.h, joint_heading.h and two_dof_axes.h.
SIZES_C = "#include \"coahrs/chain.h\"\n" + "".join(
    f"char coahrs_sizeof_{name}[sizeof({name})];\n" for name in STRUCTS) + \
    "char coahrs_chain_max_sensors[COAHRS_CHAIN_MAX_SENSORS];\n"


def tool(name):
    """Path of a cross tool (arm-none-eabi-NAME), or None."""
    return shutil.which(CROSS + name)


def have_cross():
    return all(tool(t) for t in ("gcc", "size", "nm", "objdump"))


def core_sources():
    return sorted((CORE / "src").glob("*.c"))


def run(cmd, **kw):
    """Run a command; raise with its output when it fails."""
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}")
    return proc


def compile_c(cc, flags, src, obj, extra=()):
    """Compile one C file to an object; returns the compiler's stderr (the warnings)."""
    return run([cc, *flags, f"-I{CORE / 'include'}", *extra, "-c", src, "-o", obj]).stderr


def compile_core(outdir, cc=None, flags=TARGET_FLAGS, extra=()):
    """Compile every core source; returns {source name: (object path, warnings)}."""
    cc = cc or tool("gcc")
    out = {}
    for src in core_sources():
        obj = Path(outdir) / (src.stem + ".o")
        out[src.name] = (obj, compile_c(cc, flags, src, obj, extra))
    return out


def section_sizes(path, size_tool=None):
    """Bytes of .text, .rodata, .data and .bss in an object or ELF file (size -A, summed by kind)."""
    out = run([size_tool or tool("size"), "-A", path]).stdout
    sums = {"text": 0, "rodata": 0, "data": 0, "bss": 0}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) < 2 or not parts[1].isdigit():
            continue
        name, size = parts[0], int(parts[1])
        for kind in ("text", "rodata", "data", "bss"):
            if name == "." + kind or name.startswith("." + kind + "."):
                sums[kind] += size
        if name in (".isr_vector", ".ARM.exidx", ".ARM.extab") or name.startswith(".ARM.exidx."):
            sums["rodata"] += size  # read-only tables in flash
    return sums


def defined_symbols(path, nm=None):
    """{name: (type letter, size)} of the symbols defined in an object (nm -S)."""
    syms = {}
    for line in run([nm or tool("nm"), "-S", "--defined-only", path]).stdout.splitlines():
        parts = line.split()
        if len(parts) == 4:
            syms[parts[3]] = (parts[2], int(parts[1], 16))
        elif len(parts) == 3:
            syms[parts[2]] = (parts[1], 0)
    return syms


def undefined_symbols(path, nm=None):
    """Names of the symbols an object or archive references but does not define (nm -u)."""
    names = set()
    for line in run([nm or tool("nm"), "-u", path]).stdout.splitlines():
        line = line.strip()
        if not line or line.endswith(":"):
            continue
        names.add(line.split()[-1].split("@")[0])
    return names


def struct_sizes(outdir, cc, flags, nm):
    """sizeof of the public structs for one compiler and flag set (and COAHRS_CHAIN_MAX_SENSORS, as
    "COAHRS_CHAIN_MAX_SENSORS")."""
    src = Path(outdir) / "coahrs_sizes.c"
    obj = src.with_suffix(".o")
    src.write_text(SIZES_C)
    compile_c(cc, flags, src, obj)
    syms = defined_symbols(obj, nm)
    sizes = {name: syms[f"coahrs_sizeof_{name}"][1] for name in STRUCTS}
    sizes["COAHRS_CHAIN_MAX_SENSORS"] = syms["coahrs_chain_max_sensors"][1]
    return sizes


def calls_by_function(obj):
    """{function: set of called symbols} from the relocations of an object's code (objdump -dr)."""
    calls = {}
    fn = None
    out = run([tool("objdump"), "-dr", obj]).stdout
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:", line)
        if m:
            fn = m.group(1)
            calls.setdefault(fn, set())
            continue
        m = re.search(r"R_ARM_THM_(?:CALL|JUMP24|JUMP19|PC22)\s+(\S+)", line)
        if m and fn is not None:
            calls[fn].add(m.group(1).split("+")[0])
    return calls


def stack_report(outdir, roots=STACK_ROOTS):
    """{root: (deepest stack in bytes of the core's own frames from it, that path as [(function,
    frame bytes)])} for each of `roots`, and the functions with a dynamic frame (-fcallgraph-info=su)."""
    frames, edges = {}, {}
    for src in core_sources():
        obj = Path(outdir) / f"cg_{src.stem}.o"
        compile_c(tool("gcc"), TARGET_FLAGS, src, obj, ["-fcallgraph-info=su"])
        text = obj.with_suffix(".ci").read_text()
        for m in re.finditer(r'node: \{ title: "([^"]+)" label: "([^"\\]+)\\n[^"]*?\\n(\d+) bytes \(([^)]+)\)', text):
            name = m.group(1).rsplit(":", 1)[-1]
            frames[name] = (int(m.group(3)), m.group(4))
        for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
            a, b = (s.rsplit(":", 1)[-1] for s in m.groups())
            edges.setdefault(a, set()).add(b)

    memo = {}

    def deepest(fn, seen=()):
        if fn in memo:
            return memo[fn]
        if fn in seen:
            raise RuntimeError(f"recursion through {fn}: no static stack bound")
        best = (0, [])
        for callee in edges.get(fn, ()):
            if callee in frames:
                best = max(best, deepest(callee, seen + (fn,)), key=lambda t: t[0])
        memo[fn] = (frames[fn][0] + best[0], [fn] + best[1])
        return memo[fn]

    stacks = {}
    for root in roots:
        total, path = deepest(root)
        stacks[root] = (total, [(f, frames[f][0]) for f in path])
    dynamic = sorted(f for f, (_, kind) in frames.items() if kind != "static")
    return stacks, dynamic


def link_firmware(outdir, core_objects=None, extra_sources=(), extra_link=()):
    """Link the example firmware; returns (ELF path, map path). Raises when the link fails.

    core_objects: the core compiled with TARGET_FLAGS (compiled here when None); extra_sources are
    compiled and linked too (extra_link, e.g. -Wl,-u,name, keeps their functions through --gc-sections).
    """
    outdir = Path(outdir)
    objs = []
    sources = [EXAMPLE / "main.c", EXAMPLE / "startup_cm4.c", *map(Path, extra_sources)]
    if core_objects is None:
        sources += core_sources()
    else:
        objs += list(core_objects)
    for src in sources:
        obj = outdir / f"fw_{src.stem}.o"
        compile_c(tool("gcc"), TARGET_FLAGS, src, obj)
        objs.append(obj)
    elf = outdir / "firmware.elf"
    mapfile = outdir / "firmware.map"
    run([tool("gcc"), *TARGET_FLAGS, *LINK_FLAGS, "-T", EXAMPLE / "cortex_m4.ld", f"-Wl,-Map={mapfile}",
         *extra_link, *objs, *LINK_LIBS, "-o", elf])
    return elf, mapfile


def map_contributions(mapfile):
    """Bytes of code and read-only data in the linked image per input file (from the linker map)."""
    text = Path(mapfile).read_text()
    # Only the output sections that end up in flash.
    start = text.find("Linker script and memory map")
    text = text[start:]
    contrib = {}
    pat = re.compile(r"^ (\.(?:text|rodata|isr_vector)\S*)\s*\n?\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+(\S+)$", re.M)
    for m in pat.finditer(text):
        size = int(m.group(2), 16)
        if size == 0:
            continue
        origin = m.group(3)
        am = re.search(r"([^/]+\.a)\(([^)]+)\)$", origin)
        if am:
            key = f"{am.group(1)}({am.group(2)})"
        else:
            key = Path(origin).name
        contrib[key] = contrib.get(key, 0) + size
    return contrib


# Double-precision routines: the soft-float helpers of the ARM run-time ABI and libm's double functions.
DOUBLE_HELPER = re.compile(r"^__aeabi_(?:d[a-z0-9]+|[fil]2d|ui2d|ul2d)$|^__(?:adddf3|subdf3|muldf3|divdf3|extendsfdf2|"
                           r"truncdfsf2|floatsidf|floatunsidf|fixdfsi|fixunsdfsi|(?:eq|ne|lt|le|gt|ge|un)df2)$")
DOUBLE_LIBM = {"sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "expm1", "log", "log1p", "log10",
               "log2", "pow", "hypot", "fabs", "floor", "ceil", "fmod", "round", "lround", "trunc", "sinh", "cosh",
               "tanh", "cbrt", "copysign", "fmin", "fmax", "ldexp", "frexp", "modf", "rint", "nearbyint", "scalbn"}


def is_double_routine(symbol):
    """True for a soft double-precision helper or a double libm function (as opposed to sqrtf etc.)."""
    return bool(DOUBLE_HELPER.match(symbol)) or symbol in DOUBLE_LIBM


def compiler_version(cc):
    return run([cc, "--version"]).stdout.splitlines()[0]


def measure():
    """Every number of the report, as a dict."""
    host_cc = shutil.which("cc") or shutil.which("gcc")
    host_nm = shutil.which("nm")
    if not have_cross():
        raise SystemExit("arm-none-eabi-gcc/size/nm/objdump not found (apt-get install gcc-arm-none-eabi)")
    if host_cc is None or host_nm is None:
        raise SystemExit("host cc/nm not found")
    with tempfile.TemporaryDirectory() as tmp:
        objs = compile_core(tmp, extra=WARNING_FLAGS)
        per_object = {name: section_sizes(obj) for name, (obj, _) in objs.items()}
        promotions = [l for _, w in objs.values() for l in w.splitlines()
                      if "-Wdouble-promotion" in l or "-Wfloat-conversion" in l]
        doubles = {}
        for obj, _ in objs.values():
            for fn, called in calls_by_function(obj).items():
                hits = sorted(c for c in called if is_double_routine(c))
                if hits:
                    doubles[fn] = hits
        target = struct_sizes(tmp, tool("gcc"), TARGET_FLAGS, tool("nm"))
        host = struct_sizes(tmp, host_cc, HOST_FLAGS, host_nm)
        stacks, dynamic = stack_report(tmp)
        elf, mapfile = link_firmware(tmp)
        firmware = section_sizes(elf)
        contrib = map_contributions(mapfile)
    return {
        "cross_version": compiler_version(tool("gcc")),
        "host_version": compiler_version(host_cc),
        "per_object": per_object,
        "promotions": promotions,
        "doubles": doubles,
        "target_structs": target,
        "host_structs": host,
        "stacks": stacks,
        "stack_dynamic": dynamic,
        "firmware": firmware,
        "contrib": contrib,
    }


def _group(key):
    if key.startswith("fw_"):
        stem = key[3:].rsplit(".", 1)[0]
        if (CORE / "src" / f"{stem}.c").exists():
            return "coahrs core (core/src)"
        return "example (main.c, startup_cm4.c)"
    if key.startswith("libm"):
        return "libm (newlib)"
    if key.startswith("libgcc"):
        return "libgcc (soft-float helpers)"
    if key.startswith("libc"):
        return "libc (newlib-nano: memcpy, memset, errno)"
    return "other"


def render(r):
    kinds = ("text", "rodata", "data", "bss")
    lines = [
        "# coahrs on a Cortex-M4F: code, state and stack size",
        "",
        "Generated by `python3 bench/embedded_size.py --write` (do not edit by hand; rerun it after",
        "changing the core). Compilers:",
        "",
        f"- target: `{r['cross_version']}`",
        f"- host: `{r['host_version']}`",
        "",
        "Target flags (float build of the core: `COAHRS_USE_FLOAT`):",
        "",
        f"    {' '.join(TARGET_FLAGS)}",
        "",
        "## Code size per object (bytes)",
        "",
        "`arm-none-eabi-size -A` of each object, sections summed by kind (`.text.*` is code and",
        "its literal pools, `.rodata.*` the const tables: the default parameter sets and the",
        "parameter names of `coahrs_params_check` and `coahrs_joint_params_check`). `.data` +",
        "`.bss` = 0: the core has no mutable global state.",
        "",
        "| object | text | rodata | data | bss | total |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    total = {k: 0 for k in kinds}
    for name, s in sorted(r["per_object"].items()):
        lines.append(f"| {Path(name).stem}.o | " + " | ".join(str(s[k]) for k in kinds) + f" | {sum(s.values())} |")
        for k in kinds:
            total[k] += s[k]
    lines.append("| **total** | " + " | ".join(f"**{total[k]}**" for k in kinds) + f" | **{sum(total.values())}** |")
    lines += [
        "",
        "Functions are in their own sections (`-ffunction-sections`), so a firmware linked with",
        "`-Wl,--gc-sections` keeps only what it calls (the batch and state functions, for example,",
        "go when unused).",
        "",
        "## State size (bytes)",
        "",
        "`sizeof`, read as the size of `char x[sizeof(T)]` with `nm -S`. The observer object holds",
        "everything of one sensor (parameters, derived coefficients, state), a `CoahrsJointHeading`",
        "everything of one joint; with the stack, they are all the RAM the core needs.",
        "",
        "| struct | Cortex-M4F, float | host, double |",
        "|---|---:|---:|",
    ]
    for name in STRUCTS:
        lines.append(f"| `{name}` | {r['target_structs'][name]} | {r['host_structs'][name]} |")
    n_max = r["target_structs"]["COAHRS_CHAIN_MAX_SENSORS"]
    lines += [
        "",
        f"`CoahrsChain`'s size is for `COAHRS_CHAIN_MAX_SENSORS` = {n_max} (chain.h; define it before",
        "including the header, the same for the library and its users) and scales with it: every",
        "sensor slot holds a `CoahrsObserver`, a `CoahrsJointHeading`, its parent index, its attitude",
        "and two flag words, used or not. A `CoahrsTwoDofAxes` (one per 2-DoF joint whose axes are",
        "fitted on the fly, kept outside the chain, `coahrs_chain_update_fitting`) is nearly all its",
        "window: `COAHRS_TWO_DOF_MAX_ROWS` rows of 14 numbers (750: 30 s at 25 Hz; two_dof_axes.h) and",
        "twice as many numbers of scratch; its stack is that of a fit, on the samples where one is due.",
        "",
        "## Stack",
        "",
        "Deepest path of the core's own frames from each per-sample entry point (GCC",
        "`-fcallgraph-info=su`, same flags), plus the frame of the libm function called at its end",
        "(newlib's single-precision functions: small, but not measured here):",
        "",
        "| entry point | bytes |",
        "|---|---:|",
    ]
    lines += [f"| `{root}` | **{total}** |" for root, (total, _) in r["stacks"].items()]
    lines.append("")
    for root, (_, path) in r["stacks"].items():
        lines += [f"`{root}`:", "", "    " + " -> ".join(f"{f} ({n})" for f, n in path), ""]
    if r["stack_dynamic"]:
        lines += [f"Functions with a dynamic frame (not bounded statically): {', '.join(r['stack_dynamic'])}.", ""]
    else:
        lines += ["Every frame is static (no VLA, no alloca) and there is no recursion.", ""]
    fw = r["firmware"]
    lines += [
        "## Example firmware",
        "",
        "examples/embedded (`main.c`: a static `CoahrsObserver`, the extended defaults, 100 Hz loop;",
        "`startup_cm4.c`, `cortex_m4.ld`) linked with",
        "",
        f"    arm-none-eabi-gcc <target flags> {' '.join(LINK_FLAGS)} -T cortex_m4.ld ... {' '.join(LINK_LIBS)}",
        "",
        "no syscalls are linked, so any use of malloc (`_sbrk`) or stdio (`_write`) would fail to",
        "link. Whole image (flash = text + rodata + data; RAM = data + bss, plus the stack):",
        "",
        "| text | rodata | data | bss | flash | RAM |",
        "|---:|---:|---:|---:|---:|---:|",
        f"| {fw['text']} | {fw['rodata']} | {fw['data']} | {fw['bss']} | {fw['text'] + fw['rodata'] + fw['data']} "
        f"| {fw['data'] + fw['bss']} |",
        "",
        "Flash (code + read-only data) by origin:",
        "",
        "| origin | bytes |",
        "|---|---:|",
    ]
    groups = {}
    for key, size in r["contrib"].items():
        groups[_group(key)] = groups.get(_group(key), 0) + size
    for g, size in sorted(groups.items(), key=lambda t: -t[1]):
        lines.append(f"| {g} | {size} |")
    lines += [
        "",
        "The biggest library members:",
        "",
        "| member | bytes |",
        "|---|---:|",
    ]
    libs = sorted(((k, v) for k, v in r["contrib"].items() if ".a(" in k), key=lambda t: -t[1])
    for key, size in libs[:15]:
        lines.append(f"| {key} | {size} |")
    lines += [
        "",
        "The firmware's `.data` is newlib's reentrancy structure (`errno` of the libm wrappers);",
        "its `.bss` is the example's static observer, its outputs and the sensor stub. With",
        "`-fno-math-errno`, `sqrtf` becomes the `vsqrt.f32` instruction.",
        "",
    ]
    lines += [
        "## Double precision in the float build",
        "",
        "`-Wdouble-promotion` and `-Wfloat-conversion` (with the core's warning set): "
        + (f"{len(r['promotions'])} warning(s):" if r["promotions"] else "no warnings."),
        "",
    ]
    lines += [f"    {l}" for l in r["promotions"]] + ([""] if r["promotions"] else [])
    if r["doubles"]:
        lines += [
            "Explicit casts to double are not promotions; these functions still call double-precision",
            "routines (soft-float on this FPU), found from the objects' relocations:",
            "",
            "| function | double routines called |",
            "|---|---|",
        ]
        for fn, hits in sorted(r["doubles"].items()):
            lines.append(f"| `{fn}` | {', '.join(f'`{h}`' for h in hits)} |")
        lines += [
            "",
            "`coahrs_params_check` (and `rotation_defect`, which it calls) runs once per",
            "`coahrs_observer_init`/`set_params`, `coahrs_joint_params_check` once per",
            "`coahrs_joint_heading_init`/`coahrs_chain_init`, not per sample: their result type",
            "`CoahrsParamCheck` is double by API. Any other function here puts double arithmetic on the",
            "per-sample path and pulls libm's double functions into the image (see the library members",
            "above).",
            "",
        ]
    else:
        lines += ["No function calls a double-precision routine.", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help=f"write {REPORT.relative_to(ROOT)} instead of stdout")
    args = ap.parse_args(argv)
    text = render(measure())
    if args.write:
        REPORT.write_text(text)
        print(f"wrote {REPORT.relative_to(ROOT)}")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
