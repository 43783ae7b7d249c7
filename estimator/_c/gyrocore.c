/* gyrocal's compiled core: the per-sample strapdown mechanization with the epoch integrals, the
 * covariance propagation P <- sym(Phi P Phi^T) + diag(Q), and the Kalman measurement update with
 * Schmidt consider states. Each function is a line-by-line transcription of the Python reference
 * (estimator/calibrator.py `Calibrator._mechanize`, `Calibrator._propagate`,
 * estimator/eskf.py `ErrorStateFilter.update`), with the same operation order so that the
 * mechanization gives the same bits and the matrix products agree to rounding (~1e-16 relative).
 *
 * Plain C99, no allocation, no globals, no I/O. Matrices are row-major, n x n doubles.
 * Fused multiply-add contraction is switched off: x86-64's baseline has no FMA, but on aarch64
 * GCC would otherwise contract a*b + c and the mechanization would no longer match Python's bits. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize ("fp-contract=off")
#endif

#include <math.h>
#include "gyrocore.h"

/* ------------------------------------------------------------------ mechanization
 * blk: n rows of 10 (t, gyro xyz rad/s, accel xyz m/s^2, mag xyz uT or NaN).
 * par: bg[3] sg[3] ba[3] sa[3] w_ie_n[3] g nominal_dt scale_g scale_a        (19)
 * st (in/out): q_nb[4] v_n[3] r_n[3] last_t                                  (11)
 * out: C[9] W[9] F[9] fn[3] T yaw v_end[3] (before Coriolis) mag_row q_at_mag[4]  (41)
 * gaps: the dt of each gap (dt > 5 nominal), in order; returns their number. */
int gc_mechanize(const double *blk, int n, const double *par, double *st, double *out, double *gaps)
{
    const double bgx = par[0], bgy = par[1], bgz = par[2];
    const double sgx = par[3], sgy = par[4], sgz = par[5];
    const double bax = par[6], bay = par[7], baz = par[8];
    const double sax = par[9], say = par[10], saz = par[11];
    const double wN = par[12], wE = par[13], wD = par[14];
    const double g = par[15], nominal = par[16];
    const int scale_g = par[17] != 0.0, scale_a = par[18] != 0.0;
    const double kgx = 1.0 / (1.0 + sgx), kgy = 1.0 / (1.0 + sgy), kgz = 1.0 / (1.0 + sgz);
    const double kax = 1.0 / (1.0 + sax), kay = 1.0 / (1.0 + say), kaz = 1.0 / (1.0 + saz);
    const double max_dt = 5.0 * nominal;
    double w = st[0], x = st[1], y = st[2], z = st[3];
    double vN = st[4], vE = st[5], vD = st[6];
    double rN = st[7], rE = st[8], rD = st[9];
    double last_t = st[10];
    double C0 = 0, C1 = 0, C2 = 0, C3 = 0, C4 = 0, C5 = 0, C6 = 0, C7 = 0, C8 = 0;
    double W0 = 0, W1 = 0, W2 = 0, W3 = 0, W4 = 0, W5 = 0, W6 = 0, W7 = 0, W8 = 0;
    double F0 = 0, F1 = 0, F2 = 0, F3 = 0, F4 = 0, F5 = 0, F6 = 0, F7 = 0, F8 = 0;
    double fn0 = 0, fn1 = 0, fn2 = 0, T = 0, yaw = 0;
    double mag_row = -1.0, qm0 = 0, qm1 = 0, qm2 = 0, qm3 = 0;
    int n_gaps = 0;
    for (int i = 0; i < n; i++) {
        const double *row = blk + 10 * i;
        double t = row[0];
        double dt = t - last_t;
        if (dt <= 0.0)
            continue;
        if (dt > max_dt) {
            gaps[n_gaps++] = dt;
            dt = nominal;
        }
        last_t = t;
        double gx = (row[1] - bgx) * kgx;
        double gy = (row[2] - bgy) * kgy;
        double gz = (row[3] - bgz) * kgz;
        double ax = (row[4] - bax) * kax;
        double ay = (row[5] - bay) * kay;
        double az = (row[6] - baz) * kaz;
        double rx = gx * dt, ry = gy * dt, rz = gz * dt;
        double th2 = rx * rx + ry * ry + rz * rz;
        double qw, k;
        if (th2 < 0.01) {
            qw = 1.0 - th2 * (0.125 - th2 / 384.0);
            k = 0.5 - th2 * (1.0 / 48.0 - th2 / 3840.0);
        } else {
            double th = sqrt(th2);
            qw = cos(0.5 * th);
            k = sin(0.5 * th) / th;
        }
        double qx = rx * k, qy = ry * k, qz = rz * k;
        double nw = w * qw - x * qx - y * qy - z * qz;
        double nx = w * qx + x * qw + y * qz - z * qy;
        double ny = w * qy - x * qz + y * qw + z * qx;
        double nz = w * qz + x * qy - y * qx + z * qw;
        w = nw; x = nx; y = ny; z = nz;
        double c00 = 1 - 2 * (y * y + z * z), c01 = 2 * (x * y - w * z), c02 = 2 * (x * z + w * y);
        double c10 = 2 * (x * y + w * z), c11 = 1 - 2 * (x * x + z * z), c12 = 2 * (y * z - w * x);
        double c20 = 2 * (x * z - w * y), c21 = 2 * (y * z + w * x), c22 = 1 - 2 * (x * x + y * y);
        double fN = c00 * ax + c01 * ay + c02 * az;
        double fE = c10 * ax + c11 * ay + c12 * az;
        double fD = c20 * ax + c21 * ay + c22 * az;
        double nN = vN + fN * dt, nE = vE + fE * dt, nD = vD + (fD + g) * dt;
        rN += 0.5 * (vN + nN) * dt; rE += 0.5 * (vE + nE) * dt; rD += 0.5 * (vD + nD) * dt;
        vN = nN; vE = nE; vD = nD;
        C0 += c00 * dt; C1 += c01 * dt; C2 += c02 * dt;
        C3 += c10 * dt; C4 += c11 * dt; C5 += c12 * dt;
        C6 += c20 * dt; C7 += c21 * dt; C8 += c22 * dt;
        if (scale_g) {
            W0 += c00 * rx; W1 += c01 * ry; W2 += c02 * rz;
            W3 += c10 * rx; W4 += c11 * ry; W5 += c12 * rz;
            W6 += c20 * rx; W7 += c21 * ry; W8 += c22 * rz;
        }
        if (scale_a) {
            double axd = ax * dt, ayd = ay * dt, azd = az * dt;
            F0 += c00 * axd; F1 += c01 * ayd; F2 += c02 * azd;
            F3 += c10 * axd; F4 += c11 * ayd; F5 += c12 * azd;
            F6 += c20 * axd; F7 += c21 * ayd; F8 += c22 * azd;
        }
        fn0 += fN * dt; fn1 += fE * dt; fn2 += fD * dt;
        yaw += (c20 * gx + c21 * gy + c22 * gz) * dt;
        T += dt;
        if (row[7] == row[7]) {
            mag_row = (double)i;
            qm0 = w; qm1 = x; qm2 = y; qm3 = z;
        }
    }
    double q0 = w, q1 = x, q2 = y, q3 = z;
    if (T > 0.0) {  /* q <- exp(-omega_ie T) (x) q  (rotation.quat_from_rotvec, quat_mul) */
        double ex = -wN * T, ey = -wE * T, ez = -wD * T;
        double th2 = ex * ex + ey * ey + ez * ez, aw, s;
        if (th2 < 1e-12) {
            s = 0.5 - th2 / 48.0;
            aw = 1.0 - th2 / 8.0;
        } else {
            double th = sqrt(th2);
            s = sin(0.5 * th) / th;
            aw = cos(0.5 * th);
        }
        double axq = ex * s, ayq = ey * s, azq = ez * s;
        q0 = aw * w - axq * x - ayq * y - azq * z;
        q1 = aw * x + axq * w + ayq * z - azq * y;
        q2 = aw * y - axq * z + ayq * w + azq * x;
        q3 = aw * z + axq * y - ayq * x + azq * w;
    }
    double nq = sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3);  /* rotation.quat_normalize */
    if (q0 < 0)
        nq = -nq;
    st[0] = q0 / nq; st[1] = q1 / nq; st[2] = q2 / nq; st[3] = q3 / nq;
    double cN = -2 * (wE * vD - wD * vE) * T, cE = -2 * (wD * vN - wN * vD) * T, cD = -2 * (wN * vE - wE * vN) * T;
    st[4] = vN + cN; st[5] = vE + cE; st[6] = vD + cD;
    st[7] = rN; st[8] = rE; st[9] = rD;
    st[10] = last_t;
    out[0] = C0; out[1] = C1; out[2] = C2; out[3] = C3; out[4] = C4; out[5] = C5; out[6] = C6; out[7] = C7; out[8] = C8;
    out[9] = W0; out[10] = W1; out[11] = W2; out[12] = W3; out[13] = W4; out[14] = W5; out[15] = W6; out[16] = W7; out[17] = W8;
    out[18] = F0; out[19] = F1; out[20] = F2; out[21] = F3; out[22] = F4; out[23] = F5; out[24] = F6; out[25] = F7; out[26] = F8;
    out[27] = fn0; out[28] = fn1; out[29] = fn2;
    out[30] = T; out[31] = yaw;
    out[32] = vN; out[33] = vE; out[34] = vD;
    out[35] = mag_row;
    out[36] = qm0; out[37] = qm1; out[38] = qm2; out[39] = qm3;
    return n_gaps;
}

/* ------------------------------------------------------------------ covariance propagation
 * Pout = sym(Phi P Phi^T + diag(Q)), sym(A) = (A + A^T) / 2 (as the Python: Q on the diagonal, then
 * 0.5 (P + P^T)). Phi is identity plus a few blocks: only its non-zeros are visited.
 * Each element is summed over Phi's non-zeros in column order from 0.0: A = Phi P row by row, then
 * B = A Phi^T computed as its transpose Bt = Phi A^T, so that both products run along contiguous rows
 * (the same sums, element by element, as B[i][j] = sum_k A[i][k] Phi[j][k]; 6.6 -> 4.9 us at n = 32).
 * work: n*n (A, then Bt) + n*n (A^T) doubles; idx: n*n ints, cnt: n ints. */
/* Y = Phi X for a Phi whose nonzeros of row i are idx[i n .. i n + cnt[i]): each row of Y summed
   along the contiguous rows of X (gc_propagate's two products) */
static void sparse_rows(const double *Phi, const int *idx, const int *cnt, const double *X, int n, double *Y)
{
    for (int i = 0; i < n; i++) {
        double *Yi = Y + (long)i * n;
        for (int j = 0; j < n; j++)
            Yi[j] = 0.0;
        for (int c = 0; c < cnt[i]; c++) {
            int k = idx[(long)i * n + c];
            double f = Phi[(long)i * n + k];
            const double *Xk = X + (long)k * n;
            for (int j = 0; j < n; j++)
                Yi[j] += f * Xk[j];
        }
    }
}

void gc_propagate(const double *P, const double *Phi, const double *Q, int n, double *Pout,
                  double *work, int *idx, int *cnt)
{
    double *A = work, *At = work + (long)n * n, *Bt = work;
    for (int i = 0; i < n; i++) {
        int c = 0;
        for (int k = 0; k < n; k++)
            if (Phi[(long)i * n + k] != 0.0)
                idx[(long)i * n + c++] = k;
        cnt[i] = c;
    }
    sparse_rows(Phi, idx, cnt, P, n, A);  /* A = Phi P */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++)
            At[(long)j * n + i] = A[(long)i * n + j];
    sparse_rows(Phi, idx, cnt, At, n, Bt);  /* Bt[j][i] = B[i][j] = sum_k Phi[j][k] A[i][k] (A is overwritten: At holds it) */
    for (int i = 0; i < n; i++)
        Bt[(long)i * n + i] += Q[i];
    for (int i = 0; i < n; i++) {
        Pout[(long)i * n + i] = Bt[(long)i * n + i];
        for (int j = i + 1; j < n; j++) {
            double s = 0.5 * (Bt[(long)j * n + i] + Bt[(long)i * n + j]);  /* 0.5 (B[i][j] + B[j][i]) */
            Pout[(long)i * n + j] = s;
            Pout[(long)j * n + i] = s;
        }
    }
}

/* ------------------------------------------------------------------ measurement update
 * z (m), H (m x n), R: (m) diagonal when r_full == 0, else (m x m). consider: n bytes (1: Schmidt
 * consider state). limit: the NIS gate (used when gate != 0).
 * Returns 0 accepted (Pout and dx written), 1 singular innovation covariance, 2 gated; Sdiag (m) and
 * *nis are written in every case (nis = inf when singular).
 * work: n*m (PHt) + n*m (K) + 2*m*m (S, Sinv) + m doubles (n >= m); hidx: m*n ints, hcnt: m ints. */
int gc_update(const double *P, int n, const double *H, int m, const double *R, int r_full,
              const double *z, const unsigned char *consider, int gate, double limit,
              double *Pout, double *dx, double *Sdiag, double *nis_out,
              double *work, int *hidx, int *hcnt)
{
    double *PHt = work, *K = work + (long)n * m, *S = K + (long)n * m, *Si = S + (long)m * m;
    double *Sz = Si + (long)m * m;
    for (int a = 0; a < m; a++) {
        int c = 0;
        for (int k = 0; k < n; k++)
            if (H[(long)a * n + k] != 0.0)
                hidx[(long)a * n + c++] = k;
        hcnt[a] = c;
    }
    /* PHt = P H^T (n x m) */
    for (int i = 0; i < n; i++) {
        const double *Pi = P + (long)i * n;
        for (int a = 0; a < m; a++) {
            double s = 0.0;
            for (int c = 0; c < hcnt[a]; c++) {
                int k = hidx[(long)a * n + c];
                s += Pi[k] * H[(long)a * n + k];
            }
            PHt[(long)i * m + a] = s;
        }
    }
    /* S = H PHt + R */
    for (int a = 0; a < m; a++)
        for (int b = 0; b < m; b++) {
            double s = 0.0;
            for (int c = 0; c < hcnt[a]; c++) {
                int k = hidx[(long)a * n + c];
                s += H[(long)a * n + k] * PHt[(long)k * m + b];
            }
            S[(long)a * m + b] = s;
        }
    for (int a = 0; a < m; a++) {
        if (r_full)
            for (int b = 0; b < m; b++)
                S[(long)a * m + b] += R[(long)a * m + b];
        else
            S[(long)a * m + a] += R[a];
    }
    for (int a = 0; a < m; a++)
        Sdiag[a] = S[(long)a * m + a];
    /* Sinv: scalar (S > 0 required), else Gauss-Jordan with partial pivoting (singular: a zero pivot) */
    if (m == 1) {
        if (!(S[0] > 0.0)) {
            *nis_out = INFINITY;
            return 1;
        }
        Si[0] = 1.0 / S[0];
    } else {
        double *M = K; /* K (n*m >= m*m, n >= m) is free until the gain is formed: the m x m copy */
        for (int a = 0; a < m * m; a++) {
            M[a] = S[a];
            Si[a] = 0.0;
        }
        for (int a = 0; a < m; a++)
            Si[(long)a * m + a] = 1.0;
        for (int col = 0; col < m; col++) {
            int piv = col;
            double best = fabs(M[(long)col * m + col]);
            for (int r = col + 1; r < m; r++) {
                double v = fabs(M[(long)r * m + col]);
                if (v > best) {
                    best = v;
                    piv = r;
                }
            }
            if (!(best > 0.0) || !isfinite(best)) {
                *nis_out = INFINITY;
                return 1;
            }
            if (piv != col)
                for (int b = 0; b < m; b++) {
                    double t = M[(long)col * m + b]; M[(long)col * m + b] = M[(long)piv * m + b]; M[(long)piv * m + b] = t;
                    t = Si[(long)col * m + b]; Si[(long)col * m + b] = Si[(long)piv * m + b]; Si[(long)piv * m + b] = t;
                }
            double d = M[(long)col * m + col];
            for (int b = 0; b < m; b++) {
                M[(long)col * m + b] /= d;
                Si[(long)col * m + b] /= d;
            }
            for (int r = 0; r < m; r++) {
                if (r == col)
                    continue;
                double f = M[(long)r * m + col];
                if (f == 0.0)
                    continue;
                for (int b = 0; b < m; b++) {
                    M[(long)r * m + b] -= f * M[(long)col * m + b];
                    Si[(long)r * m + b] -= f * Si[(long)col * m + b];
                }
            }
        }
    }
    /* Sz = Sinv z, nis = z . Sz */
    double nis = 0.0;
    for (int a = 0; a < m; a++) {
        double s = 0.0;
        for (int b = 0; b < m; b++)
            s += Si[(long)a * m + b] * z[b];
        Sz[a] = s;
    }
    for (int a = 0; a < m; a++)
        nis += z[a] * Sz[a];
    *nis_out = nis;
    if (gate && !(nis <= limit))
        return 2;
    /* K = PHt Sinv, dx = PHt Sz */
    for (int i = 0; i < n; i++) {
        const double *Ri = PHt + (long)i * m;
        double s = 0.0;
        for (int a = 0; a < m; a++) {
            double kk = 0.0;
            for (int b = 0; b < m; b++)
                kk += Ri[b] * Si[(long)b * m + a];
            K[(long)i * m + a] = kk;
            s += Ri[a] * Sz[a];
        }
        dx[i] = s;
    }
    /* Schmidt consider states: when any consider state has a non-zero variance, their dx is zero
     * and their consider-consider block keeps its prior (eskf.py) */
    int schmidt = 0;
    for (int i = 0; i < n; i++)
        if (consider[i] && P[(long)i * n + i] != 0.0)
            schmidt = 1;
    for (int i = 0; i < n; i++) {
        const double *Ki = K + (long)i * m;
        for (int j = 0; j < n; j++) {
            if (schmidt && consider[i] && consider[j]) {
                Pout[(long)i * n + j] = P[(long)i * n + j];
                continue;
            }
            const double *Rj = PHt + (long)j * m;
            double s = 0.0;
            for (int a = 0; a < m; a++)
                s += Ki[a] * Rj[a];
            Pout[(long)i * n + j] = P[(long)i * n + j] - s;
        }
    }
    if (schmidt)
        for (int i = 0; i < n; i++)
            if (consider[i])
                dx[i] = 0.0;
    return 0;
}

/* ------------------------------------------------------------------ motion detector window
 * The standardised window of MotionDetector._periodicity, transposed for the FFT: with b the n x ch
 * window (row-major), x = b - mean(b) and out (ch x n) = (x / (std(x) + 1e-9))^T, per channel, in
 * numpy's operation order (a column sum runs down the rows from 0.0 (add.reduce along axis 0 of a
 * C-contiguous array); mean = sum / n; std = sqrt(sum((x - mean(x))^2) / n)), so the same bits.
 * ch <= 16. */
void gc_standardize(const double *b, int n, int ch, double *out)
{
    double m[16], s[16];
    if (ch > 16)
        return;
    for (int j = 0; j < ch; j++)
        m[j] = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < ch; j++)
            m[j] += b[(long)i * ch + j];
    for (int j = 0; j < ch; j++) {
        m[j] = m[j] / (double)n;
        s[j] = 0.0;
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < ch; j++) {
            double x = b[(long)i * ch + j] - m[j];
            out[(long)j * n + i] = x;
            s[j] += x;
        }
    for (int j = 0; j < ch; j++) {
        double mx = s[j] / (double)n, q = 0.0;
        const double *xj = out + (long)j * n;
        for (int i = 0; i < n; i++) {
            double d = xj[i] - mx;
            q += d * d;
        }
        s[j] = sqrt(q / (double)n) + 1e-9;
    }
    for (int j = 0; j < ch; j++) {
        double *xj = out + (long)j * n;
        for (int i = 0; i < n; i++)
            xj[i] = xj[i] / s[j];
    }
}

/* ------------------------------------------------------------------ one output epoch
 * gc_mechanize, then what Calibrator._process_epoch does with its result on the Python core:
 * acc (32: C[9] W[9] F[9] fn[3] T yaw, the filter epoch's integrals) = this epoch's when first != 0,
 * else acc += this epoch's (element by element, as numpy's acc.C += ep.C ...); the window velocity
 * statistics v_sum (3) += v_end, v_sq (3) += v_end * v_end; and MotionDetector.push of the raw
 * samples when mrows is not NULL: its newest mk rows (every row, also those the mechanization skips)
 * into mrows (mk x 4: |f|, gyro xyz), |f| = sqrt((ax^2 + az^2) + ay^2), the order in which numpy's
 * einsum "ij,ij->i" sums 3 columns. Returns the number of gaps. */
int gc_epoch(const double *blk, int n, const double *par, double *st, double *out, double *gaps,
             double *acc, int first, double *v_sum, double *v_sq, double *mrows, int mk)
{
    int n_gaps = gc_mechanize(blk, n, par, st, out, gaps);
    if (first)
        for (int i = 0; i < 32; i++)
            acc[i] = out[i];
    else
        for (int i = 0; i < 32; i++)
            acc[i] += out[i];
    for (int i = 0; i < 3; i++) {
        double v = out[32 + i];
        v_sum[i] += v;
        v_sq[i] += v * v;
    }
    if (mrows)
        for (int r = 0; r < mk; r++) {
            const double *row = blk + 10 * (n - mk + r);
            double *m = mrows + 4 * r;
            m[0] = sqrt((row[4] * row[4] + row[6] * row[6]) + row[5] * row[5]);
            m[1] = row[1];
            m[2] = row[2];
            m[3] = row[3];
        }
    return n_gaps;
}

/* ------------------------------------------------------------------ Phi and Q of one filter epoch
 * Calibrator._propagate's transition matrix and noise from the filter epoch's integrals acc (gc_epoch),
 * element by element in the Python's operation order, then gc_propagate. Phi and Q are written (n x n,
 * n) for the caller; work, idx, cnt as gc_propagate.
 * lay (10 ints): the first index of pos, vel, att, gyro_bias, accel_bias, gyro_scale, accel_scale,
 *   v_walk, mag_hard_iron, mag_field (estimator/layout.py: 3 states each, mag_field 2).
 * prm: w_ie_n[3] decouple scale_g scale_a decay_bg decay_ba decay_s Rz_c Rz_s qvw mag_ready q_h
 *   FnC[9] FnCw[9]                                                         (34)
 *   where FnC = (0.5 Fn) @ C and FnCw = (0.5 Fn) @ Cw come from numpy (its 3x3 product's rounding).
 * Qrate: the continuous noise rates (n). */
void gc_propagate_epoch(const double *P, int n, const double *acc, const int *lay, const double *prm,
                        const double *Qrate, double *Phi, double *Q, double *Pout, double *work,
                        int *idx, int *cnt)
{
    const double *C = acc, *Cw = acc + 9, *Cf = acc + 18, *fn = acc + 27;
    const double T = acc[30];
    const int p = lay[0], v = lay[1], a = lay[2], bg = lay[3], ba = lay[4], sg = lay[5], sa = lay[6];
    const int vw = lay[7], hi = lay[8], fd = lay[9];
    const int decouple = prm[3] != 0.0, scale_g = prm[4] != 0.0, scale_a = prm[5] != 0.0;
    double Fn[9] = {0.0, -fn[2], fn[1], fn[2], 0.0, -fn[0], -fn[1], fn[0], 0.0};
    double Wie[9] = {0.0, -prm[2], prm[1], prm[2], 0.0, -prm[0], -prm[1], prm[0], 0.0};
    if (decouple)
        Fn[2] = Fn[5] = Fn[8] = 0.0;
    for (int k = 0; k < 9; k++)
        Wie[k] = Wie[k] * T;
    for (long k = 0; k < (long)n * n; k++)
        Phi[k] = 0.0;
    for (int k = 0; k < n; k++)
        Phi[(long)k * n + k] = 1.0;
#define PHI(r, c) Phi[(long)(r) * n + (c)]
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            int k = 3 * i + j;
            double id = i == j ? 1.0 : 0.0;
            PHI(a + i, a + j) = id - Wie[k];
            PHI(a + i, bg + j) = -C[k];
            PHI(v + i, a + j) = -Fn[k];
            PHI(v + i, v + j) = id - 2.0 * Wie[k];
            PHI(v + i, ba + j) = -C[k];
            PHI(v + i, bg + j) = prm[16 + k];
            PHI(p + i, v + j) = id * T;
            PHI(p + i, a + j) = -0.5 * Fn[k] * T;
            PHI(p + i, ba + j) = -0.5 * C[k] * T;
            if (scale_g) {
                PHI(a + i, sg + j) = -Cw[k];
                PHI(v + i, sg + j) = prm[25 + k];
            }
            if (scale_a)
                PHI(v + i, sa + j) = -Cf[k];
        }
    for (int i = 0; i < 3; i++) {
        PHI(bg + i, bg + i) = prm[6];
        PHI(ba + i, ba + i) = prm[7];
        PHI(sg + i, sg + i) = prm[8];
        PHI(sa + i, sa + i) = prm[8];
    }
    {
        double c = prm[9], s = prm[10];
        PHI(vw, vw) = c; PHI(vw, vw + 1) = -s; PHI(vw, vw + 2) = 0.0;
        PHI(vw + 1, vw) = s; PHI(vw + 1, vw + 1) = c; PHI(vw + 1, vw + 2) = 0.0;
        PHI(vw + 2, vw) = 0.0; PHI(vw + 2, vw + 1) = 0.0; PHI(vw + 2, vw + 2) = 1.0;
    }
#undef PHI
    for (int k = 0; k < n; k++)
        Q[k] = Qrate[k] * T;
    Q[vw] = prm[11]; Q[vw + 1] = prm[11]; Q[vw + 2] = 0.0;
    if (prm[12] == 0.0) {
        for (int k = 0; k < 3; k++)
            Q[hi + k] = 0.0;
        Q[fd] = Q[fd + 1] = 0.0;
    }
    if (decouple) {  /* q_h > 0 only when the Python adds it */
        Q[v] += prm[13];
        Q[v + 1] += prm[13];
    }
    gc_propagate(P, Phi, Q, n, Pout, work, idx, cnt);
}

/* ------------------------------------------------------------------ motion detector short window
 * MotionDetector.evaluate's statistics of the last ns rows b (ns x ch, row-major), numpy's order:
 * out[0:ch] = mean = (column sum from 0.0, down the rows) / ns; out[ch:2ch] = max(sum(x^2) / ns -
 * mean^2, 0) (einsum "ij,ij->j": the products summed down the rows from 0.0; np.maximum keeps -0.0). */
void gc_short_stats(const double *b, int ns, int ch, double *out)
{
    double *m = out, *v = out + ch;
    for (int j = 0; j < ch; j++)
        m[j] = v[j] = 0.0;
    for (int i = 0; i < ns; i++)
        for (int j = 0; j < ch; j++) {
            double x = b[(long)i * ch + j];
            m[j] += x;
            v[j] += x * x;
        }
    for (int j = 0; j < ch; j++) {
        m[j] = m[j] / (double)ns;
        double q = v[j] / (double)ns - m[j] * m[j];
        v[j] = (q >= 0.0 || q != q) ? q : 0.0;
    }
}

/* ------------------------------------------------------------------ motion detector stride lag
 * MotionDetector._periodicity after the FFT. ac (n) = the ch autocorrelations ac_ch (ch rows, `stride`
 * doubles apart; the first n of each) summed row by row (numpy's sum down axis 0: the first row, then
 * + each next), then divided by (ac[0] + 1e-12). Returns the stride lag in [lo, hi): the first local
 * maximum of ac[lo:hi] within 0.85 of its maximum, else the (first) maximum; numpy's max and argmax,
 * NaN included (the first NaN is both). hi - lo >= 3. */
int gc_stride_lag(const double *ac_ch, int ch, long stride, int n, int lo, int hi, double *ac)
{
    for (int j = 0; j < n; j++) {
        double s = ac_ch[j];
        for (int c = 1; c < ch; c++)
            s += ac_ch[c * stride + j];
        ac[j] = s;
    }
    double d = ac[0] + 1e-12;
    for (int j = 0; j < n; j++)
        ac[j] = ac[j] / d;
    const double *seg = ac + lo;
    int m = hi - lo, kmax = 0;
    double best = seg[0];
    if (best == best)
        for (int i = 1; i < m; i++) {
            double v = seg[i];
            if (v != v) {
                best = v;
                kmax = i;
                break;
            }
            if (v > best) {
                best = v;
                kmax = i;
            }
        }
    for (int i = 1; i < m - 1; i++)
        if (seg[i] >= seg[i - 1] && seg[i] >= seg[i + 1] && seg[i] >= 0.85 * best)
            return i + lo;
    return kmax + lo;
}

/* ------------------------------------------------------------------ the output epochs of one push
 * Calibrator._drain's loop on the compiled core: from row i0 of blk (n rows of 10, column 0 the time),
 * cut the output epochs by _drain's rule in its float operations, and run gc_epoch on each with
 * MotionDetector.reserve's bookkeeping of the motion window's store; at most max_ep epochs (the
 * calibrator stops at each filter epoch: its updates change the estimates in par).
 * cut (in/out): t_epoch_end, half (0.5 nominal_dt), epoch_s. The search is bisect.bisect_left's over
 *   the whole of t (the same steps, also for time stamps out of order).
 * final: the last rows of the data (an epoch that does not reach its end is cut at row n).
 * ctl (in/out ints): first (gc_epoch's, 0 after the first epoch), end (the store's MotionDetector._end),
 *   (out) the number of gaps written.
 * store: the detector's store (store_rows rows of 4), win its window length n.
 * ep (out, 13 per epoch): the epoch's end row j, its number of gaps, then st after it (q4 v3 r3 last_t).
 * gaps (out): every epoch's gaps in order (room for n - i0). mag (out): the row of blk of the last
 *   magnetometer reading and the attitude then (q4); mag[0] is left as it was when none arrived.
 * out: gc_epoch's (40). Returns the number of epochs. */
int gc_epochs(const double *blk, int n, int i0, int final, int max_ep, double *cut, const double *par,
              double *st, double *out, double *gaps, double *acc, int *ctl, double *v_sum, double *v_sq,
              double *store, int store_rows, int win, double *ep, double *mag)
{
    const double half = cut[1], epoch_s = cut[2];
    double t_end = cut[0];
    int i = i0, k = 0, n_gaps = 0;
    while (i < n && k < max_ep) {
        const double end_t = t_end, x = end_t - half;
        int lo = 0, hi = n, j;
        while (lo < hi) {
            int mid = (lo + hi) / 2;
            if (blk[10L * mid] < x)
                lo = mid + 1;
            else
                hi = mid;
        }
        j = lo;
        if (j < n) {
            if (blk[10L * j] < end_t + half)
                j++;
            if (j < i + 1)
                j = i + 1;
        } else if (!final)
            break;
        else
            j = n;
        int rows = j - i, mk = rows, e = ctl[1];  /* MotionDetector.reserve(rows) */
        if (mk >= win) {
            mk = win;
            e = 0;
        } else if (e + mk > store_rows) {
            for (long q = 0; q < 4L * win; q++)
                store[q] = store[4L * (e - win) + q];
            e = win;
        }
        ctl[1] = e + mk;
        int g = gc_epoch(blk + 10L * i, rows, par, st, out, gaps + n_gaps, acc, ctl[0], v_sum, v_sq,
                         store + 4L * e, mk);
        ctl[0] = 0;
        n_gaps += g;
        if (out[35] >= 0.0) {
            mag[0] = (double)i + out[35];
            for (int q = 0; q < 4; q++)
                mag[1 + q] = out[36 + q];
        }
        double *r = ep + 13L * k;
        r[0] = (double)j;
        r[1] = (double)g;
        for (int q = 0; q < 11; q++)
            r[2 + q] = st[q];
        i = j;
        t_end = end_t + epoch_s;
        while (i < n && blk[10L * i] >= t_end + epoch_s - half)
            t_end += epoch_s;
        k++;
    }
    cut[0] = t_end;
    ctl[2] = n_gaps;
    return k;
}
