/* The serial step loop of diskpile's native engine (src/diskpile/native/loop.py: _advance
 * with one chunk, its loops as there, and native/contact.py's contact_law and
 * pair_contact), in C: the same operations in the same order and rounding (explicit fma,
 * no contraction), so that it gives the engine's bits. benchmarks/c_twin.py compiles it
 * with each C compiler it finds, checks the bits against numba's loop and times the two in
 * turns: is a C kernel faster than numba's on this CPU? Not part of the package; when
 * loop.py changes, this file must follow it (c_twin.py stops on the first bit that
 * differs).
 *
 * advance() returns the status (0 OK, 1 REBUILD, 2 BAD) and writes (steps done, flagged
 * disk or -1, phase) to out[0..2], as loop.advance returns them. Arrays as loop.py's
 * (flat kin (N*8) and acc (N*4), pair arrays (P,), ref_pos and body flat (N*2)). */
#include <math.h>
#include <stdint.h>

enum {X, Y, VX, VY, W, R, KM, KI};
enum {FX, FY, TQ, TH};
#define KF 8
#define AF 4
#define MAX_OVERLAP 0.05

static inline void contact_law(double delta, double vn, double vt, double xi, double eta_n,
        double kn, double kt, double eta_t, double mu, double dt,
        double *fn_o, double *ft_o, double *xi_o) {
    double fn = fma(kn, delta, eta_n * vn);
    if (fn < 0.0) fn = 0.0;
    double xi_new = fma(vt, dt, xi);
    double ev = eta_t * vt;
    double ft = fma(-kt, xi_new, -ev);
    double cap = mu * fn;
    if (fabs(ft) > cap) {
        ft = copysign(cap, ft);
        xi_new = -(ft + ev) / kt;
    }
    *fn_o = fn; *ft_o = ft; *xi_o = xi_new;
}

static inline int drift(double *x, double *y, double vx, double vy, double rx, double ry,
                        double dt, double h2) {
    *x = fma(dt, vx, *x);
    *y = fma(dt, vy, *y);
    double ex = *x - rx, ey = *y - ry;
    return !(ex * ex + ey * ey <= h2);
}

#define HALF_KICK(km, ki, fx_, fy_, tq_, vx_, vy_, w_) do { \
    vx_ = fma(km, fx_, vx_); vy_ = fma(km, fy_, vy_); w_ = fma(ki, tq_, w_); } while (0)

static inline int too_deep(double r, double y) { return r - y > MAX_OVERLAP * r; }

/* returns status; out[0] = done, out[1] = first, out[2] = phase */
int64_t advance(double *restrict kin, double *restrict acc, const double *restrict mass,
        const uint32_t *restrict pair_i, const uint32_t *restrict pair_j,
        const uint64_t *restrict row, const uint64_t *restrict trow,
        const uint32_t *restrict tcol, int64_t n, int64_t npairs,
        const double *restrict rad_i, const double *restrict rad_j,
        const double *restrict eta_p, double *restrict xi, double *restrict fn,
        double *restrict ft, const double *restrict sx, const double *restrict sy,
        double *restrict fx, double *restrict fy, int8_t *restrict over,
        double *restrict xi_base, double *restrict fn_base, double *restrict ft_base,
        const double *restrict ref_pos, double height, const double *restrict body,
        const double *restrict law, double dt, const double *restrict half_skin, double lim,
        int64_t nsteps, int64_t phase, int64_t *restrict out) {
    const double kn = law[0], kt = law[1], eta_c = law[2], eta_t = law[3], mu = law[4],
        mu_b = law[5], coef = law[7];
    const int kick = dt > 0.0;
    const int per_pair = coef > 0.0;
    const int has_base = height == 0.0;
    int64_t done = 0;
    out[1] = -1;
    if (phase == 0) {
        if (nsteps <= 0) { out[0] = done; out[2] = phase; return 0; }
        int moved = 0;
        for (int64_t i = 0; i < n; i++) {
            double *k = kin + KF * i, *c = acc + AF * i;
            double vx = k[VX], vy = k[VY], w = k[W];
            HALF_KICK(k[KM], k[KI], c[FX], c[FY], c[TQ], vx, vy, w);
            k[VX] = vx; k[VY] = vy; k[W] = w;
            c[TH] = fma(dt, w, c[TH]);
            c[FX] = body[2 * i]; c[FY] = body[2 * i + 1]; c[TQ] = 0.0;
            moved |= drift(&k[X], &k[Y], vx, vy, ref_pos[2 * i], ref_pos[2 * i + 1], dt,
                           half_skin[i] * half_skin[i]);
        }
        if (moved) { out[0] = done; out[2] = 1; return 1; }
    }
    for (;;) {
        int store = !kick || done + 1 >= nsteps;
        int hit = 0;
        /* row offsets, not pointers into kin: gcc 12 vectorizes the loop only so */
        for (int64_t p = 0; p < npairs; p++) {
            uint64_t a = KF * (uint64_t)pair_i[p];
            uint64_t b = KF * (uint64_t)pair_j[p];
            double dx = kin[b + X] + sx[p] - kin[a + X];
            double dy = kin[b + Y] + sy[p] - kin[a + Y];
            double ri = rad_i[p], rj = rad_j[p];
            double rs = ri + rj;
            double d2 = fma(dx, dx, dy * dy);
            double gx0 = kin[a + VX] - kin[b + VX], gy0 = kin[a + VY] - kin[b + VY];
            double w = fma(kin[b + W], rj, kin[a + W] * ri);
            double d = sqrt(d2);
            double inv_d = d * (1.0 / d2);
            double nx = dx * inv_d, ny = dy * inv_d;
            double f_n, f_t, xi_new;
            contact_law(rs - d, fma(gx0, nx, gy0 * ny), fma(gy0, nx, fma(-gx0, ny, w)), xi[p],
                        per_pair ? eta_p[p] : eta_c, kn, kt, eta_t, mu, dt, &f_n, &f_t, &xi_new);
            double f_x = -fma(f_n, nx, f_t * ny);
            double f_y = fma(f_t, nx, -f_n * ny);
            double delta = rs - d;
            int touching = d2 < rs * rs;
            fx[p] = touching ? f_x : 0.0;
            fy[p] = touching ? f_y : 0.0;
            fn[p] = touching ? f_n : 0.0;
            ft[p] = touching ? f_t : 0.0;
            xi[p] = touching ? xi_new : 0.0;
            int o = touching & (delta > lim);
            over[p] = (int8_t)o;
            hit |= o;
        }
        if (has_base)
            for (int64_t i = 0; i < n; i++) hit |= too_deep(kin[KF * i + R], kin[KF * i + Y]);
        int flagged = hit;
        int close = store || flagged;
        int moved = 0;
        for (int64_t i = 0; i < n; i++) {      /* each disk's force: its sums, the base */
            double *k = kin + KF * i, *c = acc + AF * i;
            double yi = k[Y], ri = k[R];
            double fxi = c[FX], fyi = c[FY], tqi = c[TQ];
            for (uint64_t q = trow[i]; q < trow[i + 1]; q++) {
                uint32_t p = tcol[q];
                fxi -= fx[p]; fyi -= fy[p]; tqi = fma(ri, ft[p], tqi);
            }
            for (uint64_t p = row[i]; p < row[i + 1]; p++) {
                fxi += fx[p]; fyi += fy[p]; tqi = fma(ri, ft[p], tqi);
            }
            double delta = ri - yi;
            if (has_base && delta > 0.0) {
                double eta_n = coef > 0.0 ? coef * sqrt(mass[i]) : eta_c;
                double fnb, ftb, xb;
                contact_law(delta, -k[VY], k[VX] + k[W] * ri, xi_base[i], eta_n, kn, kt, eta_t,
                            mu_b, dt, &fnb, &ftb, &xb);
                xi_base[i] = xb; fn_base[i] = fnb; ft_base[i] = ftb;
                fxi += ftb; fyi += fnb; tqi = fma(ri, ftb, tqi);
            } else {
                xi_base[i] = fn_base[i] = ft_base[i] = 0.0;
            }
            c[FX] = fxi; c[FY] = fyi; c[TQ] = tqi;
        }
        if (!close) {       /* both half kicks, the angle, the drift: vectorized by clang */
            for (int64_t i = 0; i < n; i++) {
                double km = kin[KF * i + KM], ki = kin[KF * i + KI];
                double vxi = kin[KF * i + VX], vyi = kin[KF * i + VY], wi = kin[KF * i + W];
                double fxi = acc[AF * i + FX], fyi = acc[AF * i + FY], tqi = acc[AF * i + TQ];
                HALF_KICK(km, ki, fxi, fyi, tqi, vxi, vyi, wi);
                HALF_KICK(km, ki, fxi, fyi, tqi, vxi, vyi, wi);
                acc[AF * i + TH] = fma(dt, wi, acc[AF * i + TH]);
                acc[AF * i + FX] = body[2 * i]; acc[AF * i + FY] = body[2 * i + 1];
                acc[AF * i + TQ] = 0.0;
                kin[KF * i + VX] = vxi; kin[KF * i + VY] = vyi; kin[KF * i + W] = wi;
                double x = kin[KF * i + X], y = kin[KF * i + Y];
                moved |= drift(&x, &y, vxi, vyi, ref_pos[2 * i], ref_pos[2 * i + 1], dt,
                               half_skin[i] * half_skin[i]);
                kin[KF * i + X] = x; kin[KF * i + Y] = y;
            }
        } else if (kick) {  /* the call's last step, or a flagged one: the closing kick */
            for (int64_t i = 0; i < n; i++) {
                double *k = kin + KF * i, *c = acc + AF * i;
                HALF_KICK(k[KM], k[KI], c[FX], c[FY], c[TQ], k[VX], k[VY], k[W]);
            }
        }
        done++;
        if (flagged) {
            int64_t first = n;
            for (int64_t p = 0; p < npairs; p++) if (over[p]) { first = pair_i[p]; break; }
            if (has_base) {
                int64_t lim_i = first < n ? first : n;
                for (int64_t i = 0; i < lim_i; i++)
                    if (too_deep(kin[KF * i + R], kin[KF * i + Y])) { first = i; break; }
            }
            out[0] = done; out[1] = first; out[2] = 0; return 2;
        }
        if (close) { out[0] = done; out[2] = 0; return 0; }
        if (moved) { out[0] = done; out[2] = 1; return 1; }
    }
}
