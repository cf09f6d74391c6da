// lbm_cuda_gpu_guard COMMAND [ARGS...]: runs COMMAND where a usable CUDA GPU is present; elsewhere
// prints why and exits 77, which CTest reports as skipped (SKIP_RETURN_CODE). Lets the shared
// conformance suite run on lbm_cuda on GPU hosts while CI without a GPU stays green.
#include "device_info.hpp"

#include <cstdio>
#include <string>

#include <unistd.h>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: lbm_cuda_gpu_guard COMMAND [ARGS...]\n");
    return 2;
  }
  const std::string why = rheo::lbm_cuda::gpu_unavailable_reason();
  if (!why.empty()) {
    std::printf("skipped: needs a CUDA GPU (%s)\n", why.c_str());
    return 77;
  }
  execv(argv[1], argv + 1);
  std::perror("lbm_cuda_gpu_guard: execv");
  return 2;
}
