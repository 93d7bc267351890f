/* The xHAP forward kernel (xhap_kernel.c): what libxhap and the Python package's ctypes
 * binding (xhap.realtime.native) call. Internal to libxhap: not installed, not exported. */
#ifndef XHAP_KERNEL_H
#define XHAP_KERNEL_H

typedef struct xhap_kernel xhap_kernel;

/* " avx512f avx2 ... ": the x86 extensions xhap_kernel.c was compiled for */
extern const char xhapk_isa[];

/* params: one float32 array in the order of xhap_kernel.c's header; dims: d_top, d_op,
 * d_model, n_heads, d_hidden, L_max (<= 256). NULL on bad dims or no memory. */
xhap_kernel *xhapk_create(const float *params, const int *dims);
void xhapk_destroy(xhap_kernel *m);
int xhapk_prepare(xhap_kernel *m, const float *force, const float *op, int L);
int xhapk_finish(xhap_kernel *m, const float *op_last, float *out);
int xhapk_forward(xhap_kernel *m, const float *force, const float *op, int L, float *out);

#endif
