// The level-1 BLAS that Ipopt's vector operations call (IpBlas.cpp: ddot,
// dasum, idamax, daxpy, dcopy, dscal), defined here so that Ipopt links
// these instead of OpenBLAS's.
//
// OpenBLAS picks its kernels by CPU when it starts, and its kernels sum in
// an order of their own (blocks of 16 with fused multiply-adds, then a
// tail), so the same solve took different paths on different CPUs (issue
// 29), and on one CPU its last bits depended on what the thread had solved
// before (issue 32: one case of the 120-solve grid differed between
// --jobs 1 and 2). These loops sum left to right, with separate
// multiplies and adds (the crate compiles for the x86-64 baseline, without
// FMA and without fast math): a solve's vector arithmetic is then the same
// on every machine and in every thread. They cost nothing that shows: the
// vectors are a few thousand entries, and the factorization dominates.
//
// Fortran's conventions: arguments by reference, 1-based idamax, and a
// negative increment walks the vector from its far end.
#include <cmath>

namespace {

inline long Start(int n, int inc) {
    return inc < 0 ? static_cast<long>(1 - n) * inc : 0;
}

}  // namespace

extern "C" {

// Referenced from ic_ipopt.cpp, so that the linker loads this file (and its
// definitions, before OpenBLAS's) whenever it loads the C interface.
int ic_blas_linked = 1;

double ddot_(const int* n, const double* x, const int* incx, const double* y, const int* incy) {
    double sum = 0.0;
    if (*n <= 0) return sum;
    long ix = Start(*n, *incx), iy = Start(*n, *incy);
    for (int i = 0; i < *n; ++i, ix += *incx, iy += *incy) sum += x[ix] * y[iy];
    return sum;
}

double dasum_(const int* n, const double* x, const int* incx) {
    double sum = 0.0;
    if (*n <= 0 || *incx <= 0) return sum;
    long ix = 0;
    for (int i = 0; i < *n; ++i, ix += *incx) sum += std::fabs(x[ix]);
    return sum;
}

int idamax_(const int* n, const double* x, const int* incx) {
    if (*n < 1 || *incx <= 0) return 0;
    int best = 1;
    double largest = std::fabs(x[0]);
    long ix = *incx;
    for (int i = 2; i <= *n; ++i, ix += *incx) {
        const double v = std::fabs(x[ix]);
        if (v > largest) {
            largest = v;
            best = i;
        }
    }
    return best;
}

void daxpy_(const int* n, const double* alpha, const double* x, const int* incx, double* y, const int* incy) {
    if (*n <= 0 || *alpha == 0.0) return;
    long ix = Start(*n, *incx), iy = Start(*n, *incy);
    for (int i = 0; i < *n; ++i, ix += *incx, iy += *incy) y[iy] += *alpha * x[ix];
}

void dcopy_(const int* n, const double* x, const int* incx, double* y, const int* incy) {
    if (*n <= 0) return;
    long ix = Start(*n, *incx), iy = Start(*n, *incy);
    for (int i = 0; i < *n; ++i, ix += *incx, iy += *incy) y[iy] = x[ix];
}

void dscal_(const int* n, const double* alpha, double* x, const int* incx) {
    if (*n <= 0 || *incx <= 0) return;
    long ix = 0;
    for (int i = 0; i < *n; ++i, ix += *incx) x[ix] *= *alpha;
}

}  // extern "C"
