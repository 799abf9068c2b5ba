// Two-core FMA scaling check: how much faster two processes of pure AVX-512 FMA chains are
// than one. On a machine whose two vCPUs share one physical core the aggregate is well under 2x,
// which caps any 2-thread speed-up of compute-bound kernels. Run: bash tools/bench/fma_pair.sh
#include <immintrin.h>
#include <chrono>
#include <cstdio>
int main(){ __m512 a[8]; for(int i=0;i<8;++i)a[i]=_mm512_set1_ps(1.0f+i*1e-3f); __m512 b=_mm512_set1_ps(0.999999f), c=_mm512_set1_ps(1e-7f);
 auto t0=std::chrono::steady_clock::now();
 for(long it=0;it<200000000;++it){ for(int i=0;i<8;++i) a[i]=_mm512_fmadd_ps(a[i],b,c);} 
 double s=std::chrono::duration<double>(std::chrono::steady_clock::now()-t0).count(); float r=0; for(int i=0;i<8;++i) r+=_mm512_reduce_add_ps(a[i]);
 printf("%.2f s (%.0f GFLOP/s) %g\n", s, 200000000.0*8*32/s/1e9, r);}
