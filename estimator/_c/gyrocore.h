/* Declarations of estimator/_c/gyrocore.c (also the cdef of the cffi module: keep it plain). */
int gc_mechanize(const double *blk, int n, const double *par, double *st, double *out, double *gaps);
void gc_propagate(const double *P, const double *Phi, const double *Q, int n, double *Pout,
                  double *work, int *idx, int *cnt);
int gc_update(const double *P, int n, const double *H, int m, const double *R, int r_full,
              const double *z, const unsigned char *consider, int gate, double limit,
              double *Pout, double *dx, double *Sdiag, double *nis_out,
              double *work, int *hidx, int *hcnt);
void gc_standardize(const double *b, int n, int ch, double *out);
int gc_epoch(const double *blk, int n, const double *par, double *st, double *out, double *gaps,
             double *acc, int first, double *v_sum, double *v_sq, double *mrows, int mk);
void gc_propagate_epoch(const double *P, int n, const double *acc, const int *lay, const double *prm,
                        const double *Qrate, double *Phi, double *Q, double *Pout, double *work,
                        int *idx, int *cnt);
void gc_short_stats(const double *b, int ns, int ch, double *out);
int gc_stride_lag(const double *ac_ch, int ch, long stride, int n, int lo, int hi, double *ac);
int gc_epochs(const double *blk, int n, int i0, int final, int max_ep, double *cut, const double *par,
              double *st, double *out, double *gaps, double *acc, int *ctl, double *v_sum, double *v_sq,
              double *store, int store_rows, int win, double *ep, double *mag);
