/* Times CasADi's generated law u = F(x, r, p) for the N-link chain.
 *
 *   gcc -O2 -DN=3 time_chain.c chain3.c -lm -o time_chain3
 *   ./time_chain3 chain3.lie
 *
 * p is read from the `param` lines of the .lie file (their defaults, in order).
 * The state: q_i = 0.3 - 0.1 i, w_i = 0.2, th_i = q_i + 0.01, v_i = -0.1
 * (i from 0, states ordered q1 w1 ... qN wN th1 v1 ... thN vN as in the file), r = 0.
 * Each round calls u 10^6 / N^2 times, perturbing x[0] by 1e-12 per call; best of 20 rounds.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef N
#error "compile with -DN=<links>"
#endif
#define casadi_real double
#define casadi_int long long int

int u(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem);
int u_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w);

#define NX (4 * N)
#define NR (5 * N)
#define MAXP 256
/* 10^6 calls per round for one link, fewer for larger arms (each round well under a second). */
#define CALLS (1000000 / (N * N))
#define ROUNDS 20

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int read_params(const char *path, double *p) {
    FILE *f = fopen(path, "r");
    if (!f) { perror(path); exit(1); }
    char line[4096], name[256];
    int np = 0;
    double v;
    while (fgets(line, sizeof line, f))
        if (sscanf(line, " param %255s = %lf", name, &v) == 2 && np < MAXP) p[np++] = v;
    fclose(f);
    return np;
}

static void the_state(double *x) {
    for (int i = 0; i < N; i++) {
        double q = 0.3 - 0.1 * i;
        x[2 * i] = q;                /* q_{i+1}  */
        x[2 * i + 1] = 0.2;          /* w_{i+1}  */
        x[2 * N + 2 * i] = q + 0.01; /* th_{i+1} */
        x[2 * N + 2 * i + 1] = -0.1; /* v_{i+1}  */
    }
}

int main(int argc, char **argv) {
    if (argc < 2) { fprintf(stderr, "usage: %s chainN.lie\n", argv[0]); return 1; }
    double x[NX], r[NR] = {0}, p[MAXP], out[N];
    int np = read_params(argv[1], p);

    casadi_int n_arg, n_res, n_iw, n_w;
    u_work(&n_arg, &n_res, &n_iw, &n_w);
    const casadi_real **arg = calloc(n_arg > 3 ? n_arg : 3, sizeof *arg);
    casadi_real **res = calloc(n_res > 1 ? n_res : 1, sizeof *res);
    casadi_int *iw = calloc(n_iw + 1, sizeof *iw);
    casadi_real *w = calloc(n_w + 1, sizeof *w);
    arg[0] = x; arg[1] = r; arg[2] = p; res[0] = out;

    the_state(x);
    u(arg, res, iw, w, 0);
    printf("N=%d params=%d work: arg=%lld res=%lld iw=%lld w=%lld\n", N, np, n_arg, n_res, n_iw, n_w);
    printf("u =");
    for (int i = 0; i < N; i++) printf(" %.17g", out[i]);
    printf("\n");
    double u0 = out[0];

    double best = 1e300, sink = 0;
    for (int round = 0; round < ROUNDS; round++) {
        the_state(x);
        double t0 = now();
        for (int k = 0; k < CALLS; k++) {
            x[0] += 1e-12;
            u(arg, res, iw, w, 0);
            sink += out[0];
        }
        double t = now() - t0;
        if (t < best) best = t;
    }
    printf("ns_per_call %.2f\nu0 %.17g\n(sink %g)\n", 1e9 * best / CALLS, u0, sink);
    return 0;
}
