// Counting build of the coahrs core: how many floating-point operations one update costs.
//
// Built and run by bench/speed.py (nothing else needs it):
//
//   c++ -std=c++17 -O0 -finstrument-functions -no-pie -Icore/include bench/flop_count.cpp -o flop_count
//   ./flop_count DATA.bin RATE_HZ FRAME(0 NED, 1 ENU) VARIANT(0 paper, 1 extended) [N]
//
// DATA.bin holds N x 9 float64 values, row-major: gyr (rad/s), acc, mag. The core's sources are
// compiled here as C++ with `double` replaced by R, a double that counts every operation done on
// it: + - (ADD), * (MUL), / (DIV), sqrt, the transcendental calls (exp, tan, atan2, sin, cos,
// asin), and, not counted as flops, negations, comparisons and fabs. The code path is the real
// one, on real data, so the branches taken (rest, disturbances, saturation) are those of the data.
//
// Attribution: -finstrument-functions calls a hook on entry to and exit from every function of
// the core (-O0: nothing is inlined), so each operation is charged to the call path it ran in.
// The output, one line per call path,
//
//   node ID PARENT FUNCTION_ADDRESS CALLS ADD MUL DIV SQRT NEG CMP ABS EXP TAN ATAN2 SIN COS ASIN
//
// is turned into a table of steps by speed.py (function names from `nm` of this executable).
// The counts are per run over all N samples, the first (initialisation) sample included.

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NOI __attribute__((no_instrument_function))

enum Op { ADD, MUL, DIV, SQRT, NEG, CMP, ABS, EXP, TAN, ATAN2, SIN, COS, ASIN, N_OPS };

struct Node {
    int parent;
    void *fn;
    uint64_t calls;
    uint64_t c[N_OPS];
};

static const int kMaxNodes = 4096;
static Node g_nodes[kMaxNodes];
static int g_n_nodes = 1; // node 0: the root (outside any core function)
static int g_stack[256];
static int g_depth = 0;
static bool g_on = false;

// (parent, fn) -> node, open addressing.
static const int kHash = 8192;
static int g_hash[kHash];

NOI static int child(int parent, void *fn) {
    uintptr_t h = (reinterpret_cast<uintptr_t>(fn) * 2654435761u + static_cast<uintptr_t>(parent) * 40503u) % kHash;
    for (;;) {
        const int id = g_hash[h];
        if (id == 0) {
            if (g_n_nodes >= kMaxNodes) {
                fprintf(stderr, "flop_count: too many call paths\n");
                exit(2);
            }
            const int nid = g_n_nodes++;
            g_nodes[nid].parent = parent;
            g_nodes[nid].fn = fn;
            g_hash[h] = nid;
            return nid;
        }
        if (g_nodes[id].parent == parent && g_nodes[id].fn == fn) {
            return id;
        }
        h = (h + 1) % kHash;
    }
}

extern "C" NOI void __cyg_profile_func_enter(void *fn, void *) {
    if (!g_on) {
        return;
    }
    const int id = child(g_stack[g_depth], fn);
    g_nodes[id].calls++;
    g_stack[++g_depth] = id;
}

extern "C" NOI void __cyg_profile_func_exit(void *, void *) {
    if (g_on && g_depth > 0) {
        --g_depth;
    }
}

NOI static inline void tick(Op op) {
    if (g_on) {
        g_nodes[g_stack[g_depth]].c[op]++;
    }
}

// A double that counts.
struct R {
    double v;
    NOI R() : v(0.0) {}
    NOI R(double x) : v(x) {}
    NOI explicit operator double() const { return v; }
    NOI R &operator+=(R b) { tick(ADD); v += b.v; return *this; }
    NOI R &operator-=(R b) { tick(ADD); v -= b.v; return *this; }
    NOI R &operator*=(R b) { tick(MUL); v *= b.v; return *this; }
    NOI R &operator/=(R b) { tick(DIV); v /= b.v; return *this; }
};
NOI static inline R operator+(R a, R b) { tick(ADD); return R(a.v + b.v); }
NOI static inline R operator-(R a, R b) { tick(ADD); return R(a.v - b.v); }
NOI static inline R operator*(R a, R b) { tick(MUL); return R(a.v * b.v); }
NOI static inline R operator/(R a, R b) { tick(DIV); return R(a.v / b.v); }
NOI static inline R operator-(R a) { tick(NEG); return R(-a.v); }
NOI static inline bool operator<(R a, R b) { tick(CMP); return a.v < b.v; }
NOI static inline bool operator>(R a, R b) { tick(CMP); return a.v > b.v; }
NOI static inline bool operator<=(R a, R b) { tick(CMP); return a.v <= b.v; }
NOI static inline bool operator>=(R a, R b) { tick(CMP); return a.v >= b.v; }
NOI static inline bool operator==(R a, R b) { tick(CMP); return a.v == b.v; }
NOI static inline bool operator!=(R a, R b) { tick(CMP); return a.v != b.v; }
NOI static inline R sqrt(R a) { tick(SQRT); return R(::sqrt(a.v)); }
NOI static inline R fabs(R a) { tick(ABS); return R(::fabs(a.v)); }
NOI static inline R copysign(R a, R b) { tick(ABS); return R(::copysign(a.v, b.v)); }
NOI static inline R exp(R a) { tick(EXP); return R(::exp(a.v)); }
NOI static inline R tan(R a) { tick(TAN); return R(::tan(a.v)); }
NOI static inline R sin(R a) { tick(SIN); return R(::sin(a.v)); }
NOI static inline R cos(R a) { tick(COS); return R(::cos(a.v)); }
NOI static inline R asin(R a) { tick(ASIN); return R(::asin(a.v)); }
NOI static inline R atan2(R y, R x) { tick(ATAN2); return R(::atan2(y.v, x.v)); }
NOI static inline bool isfinite(R a) { return __builtin_isfinite(a.v); }

// The core, with coahrs_real (and every other double in it) an R.
#define double R
#include "../core/src/lma.c"
#include "../core/src/params.c"
#include "../core/src/earth.c"
#include "../core/src/observer.c"
#include "../core/src/paper.c"
#include "../core/src/extended.c"
#include "../core/src/rest.c"
#include "../core/src/bias.c"
#include "../core/src/acc_filter.c"
#include "../core/src/mag_monitor.c"
#include "../core/src/hard_iron.c"
#undef double

NOI int main(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s DATA.bin RATE_HZ FRAME VARIANT [N]\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "rb");
    if (f == NULL) {
        perror(argv[1]);
        return 2;
    }
    fseek(f, 0, SEEK_END);
    const long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    long n = bytes / static_cast<long>(9 * sizeof(double));
    if (argc > 5 && atol(argv[5]) > 0 && atol(argv[5]) < n) {
        n = atol(argv[5]);
    }
    double *x = static_cast<double *>(malloc(static_cast<size_t>(n) * 9 * sizeof(double)));
    if (fread(x, sizeof(double), static_cast<size_t>(n) * 9, f) != static_cast<size_t>(n) * 9) {
        fprintf(stderr, "%s: short read\n", argv[1]);
        return 2;
    }
    fclose(f);
    const double dt = 1.0 / atof(argv[2]);
    CoahrsParams p = atoi(argv[4]) ? coahrs_params_extended_default : coahrs_params_default;
    p.frame = atoi(argv[3]) ? COAHRS_FRAME_ENU : COAHRS_FRAME_NED;
    CoahrsObserver obs;
    if (coahrs_observer_init(&obs, &p) != COAHRS_OK) {
        fprintf(stderr, "coahrs_observer_init failed\n");
        return 2;
    }
    for (long k = 0; k < n; ++k) {
        R g[3], a[3], m[3];
        for (int i = 0; i < 3; ++i) {
            g[i] = R(x[9 * k + i]);
            a[i] = R(x[9 * k + 3 + i]);
            m[i] = R(x[9 * k + 6 + i]);
        }
        g_on = true;
        coahrs_observer_update(&obs, g, a, m, R(dt));
        g_on = false;
    }
    printf("samples %ld\n", n);
    printf("quat_last %.17g %.17g %.17g %.17g\n", obs.state.quat[0].v, obs.state.quat[1].v, obs.state.quat[2].v,
           obs.state.quat[3].v);
    for (int id = 1; id < g_n_nodes; ++id) {
        const Node &nd = g_nodes[id];
        printf("node %d %d %p %llu", id, nd.parent, nd.fn, static_cast<unsigned long long>(nd.calls));
        for (int op = 0; op < N_OPS; ++op) {
            printf(" %llu", static_cast<unsigned long long>(nd.c[op]));
        }
        printf("\n");
    }
    free(x);
    return 0;
}
