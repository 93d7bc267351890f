/* The xHAP forward kernel (xhap_kernel.c): what libxhap and the Python package's ctypes
 * binding (xhap.realtime.native) call. Internal to libxhap: not installed, not exported. */
#ifndef XHAP_KERNEL_H
#define XHAP_KERNEL_H

typedef struct xhap_kernel xhap_kernel;

/* params: one float32 array in the order of xhap_kernel.c's header; dims: d_top, d_op,
 * d_model, n_heads, d_hidden, L_max (<= 256). NULL on bad dims or no memory. */
xhap_kernel *xhap_create(const float *params, const int *dims);
void xhap_destroy(xhap_kernel *m);
int xhap_prepare(xhap_kernel *m, const float *force, const float *op, int L);
int xhap_finish(xhap_kernel *m, const float *op_last, float *out);
int xhap_forward(xhap_kernel *m, const float *force, const float *op, int L, float *out);

#endif
