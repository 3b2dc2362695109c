/* bench_c.c -- per-call timing of an rrr_sym shared library from C.
 *
 *   bench_c LIBRARY NAME N STATES PARAMS TARGET_MS REPEATS
 *
 * dlopen()s LIBRARY and times NAME_forward_dynamics(q, qd, tau, p, qdd) and
 * NAME_inverse_dynamics(q, qd, qdd, p, tau) per call, cycling over the K states
 * of STATES (float64, native byte order, K records of [q qd qdd tau], N values
 * each; written by benchmarks/bench_dynamics.py).  PARAMS is the parameter
 * vector p (float64); a library with the parameters folded in ignores it.
 *
 * Each function is first calibrated to an iteration count that takes about
 * TARGET_MS milliseconds, then timed REPEATS times.  The outputs of every call
 * are summed into a volatile variable and printed, so no call can be dropped.
 *
 * Output lines (parsed by bench_dynamics.py):
 *   check <function> <state> <v_1> ... <v_N>     for states 0..3, %.17g
 *   time <function> <iterations> <ns/call of repeat 1> ... <ns/call of repeat R>
 *   sum <sum of all outputs>
 *
 * Built with: cc -O3 -std=c99 bench_c.c -o bench_c -ldl
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void (*dyn_fn)(const double *, const double *, const double *, const double *, double *);

#define MAX_N 64
#define CHECK_STATES 4

static volatile double sink = 0.0;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static double *read_doubles(const char *path, long *count)
{
    FILE *fp = fopen(path, "rb");
    long bytes;
    double *buf;
    if (!fp) {
        fprintf(stderr, "bench_c: cannot open %s\n", path);
        exit(2);
    }
    fseek(fp, 0, SEEK_END);
    bytes = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    buf = (double *)malloc(bytes > 0 ? (size_t)bytes : 8);
    if (!buf || fread(buf, 1, (size_t)bytes, fp) != (size_t)bytes) {
        fprintf(stderr, "bench_c: cannot read %s\n", path);
        exit(2);
    }
    fclose(fp);
    *count = bytes / 8;
    return buf;
}

/* ns per call of `iters` calls of f, cycling over the K states; `off` picks
 * the third input of a record (tau for forward, qdd for inverse dynamics). */
static double run(dyn_fn f, const double *S, long K, int n, int off, const double *p, long iters)
{
    double out[MAX_N];
    double acc = 0.0, t0, t1;
    long i, k = 0;
    int j;
    const long stride = 4L * n;
    t0 = now_ns();
    for (i = 0; i < iters; ++i) {
        const double *s = S + k * stride;
        f(s, s + n, s + off, p, out);
        for (j = 0; j < n; ++j) acc += out[j];
        if (++k == K) k = 0;
    }
    t1 = now_ns();
    sink += acc;
    return (t1 - t0) / (double)iters;
}

static long calibrate(dyn_fn f, const double *S, long K, int n, int off, const double *p, double target_ms)
{
    long iters = 256, want;
    for (;;) {
        double ns = run(f, S, K, n, off, p, iters);
        if (ns * (double)iters >= 20e6 || iters >= (1L << 34)) {
            want = (long)(target_ms * 1e6 / (ns > 0.01 ? ns : 0.01));
            return want < 1000 ? 1000 : want;
        }
        iters *= 4;
    }
}

int main(int argc, char **argv)
{
    const char *names[2] = {"forward_dynamics", "inverse_dynamics"};
    dyn_fn fns[2];
    void *lib;
    int n, repeats, which, r, j, k;
    long count, np, K, iters[2];
    double *S, *P, target_ms, out[MAX_N];
    if (argc != 8) {
        fprintf(stderr, "usage: %s LIBRARY NAME N STATES PARAMS TARGET_MS REPEATS\n", argv[0]);
        return 2;
    }
    n = atoi(argv[3]);
    target_ms = atof(argv[6]);
    repeats = atoi(argv[7]);
    if (n < 1 || n > MAX_N || repeats < 1) {
        fprintf(stderr, "bench_c: bad N or REPEATS\n");
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "bench_c: dlopen failed: %s\n", dlerror());
        return 2;
    }
    for (which = 0; which < 2; ++which) {
        char symbol[256];
        void *address;
        snprintf(symbol, sizeof symbol, "%s_%s", argv[2], names[which]);
        address = dlsym(lib, symbol);
        if (!address) {
            fprintf(stderr, "bench_c: %s not found in %s\n", symbol, argv[1]);
            return 2;
        }
        memcpy(&fns[which], &address, sizeof address); /* object to function pointer, C99-clean */
    }
    S = read_doubles(argv[4], &count);
    K = count / (4L * n);
    P = read_doubles(argv[5], &np);
    if (K < 1 || count != K * 4L * n) {
        fprintf(stderr, "bench_c: %s does not hold whole records of 4*%d doubles\n", argv[4], n);
        return 2;
    }
    for (which = 0; which < 2; ++which) {
        int off = which == 0 ? 3 * n : 2 * n;
        for (k = 0; k < CHECK_STATES && k < K; ++k) {
            const double *s = S + (long)k * 4 * n;
            fns[which](s, s + n, s + off, P, out);
            printf("check %s %d", names[which], k);
            for (j = 0; j < n; ++j) printf(" %.17g", out[j]);
            printf("\n");
        }
    }
    for (which = 0; which < 2; ++which)
        iters[which] = calibrate(fns[which], S, K, n, which == 0 ? 3 * n : 2 * n, P, target_ms);
    {
        double *ns = (double *)malloc(sizeof(double) * 2 * (size_t)repeats);
        for (r = 0; r < repeats; ++r)
            for (which = 0; which < 2; ++which)
                ns[2 * r + which] = run(fns[which], S, K, n, which == 0 ? 3 * n : 2 * n, P, iters[which]);
        for (which = 0; which < 2; ++which) {
            printf("time %s %ld", names[which], iters[which]);
            for (r = 0; r < repeats; ++r) printf(" %.6g", ns[2 * r + which]);
            printf("\n");
        }
        free(ns);
    }
    printf("sum %.17g\n", (double)sink);
    free(S);
    free(P);
    return 0;
}
