// Configure-time probe (cmake/VblArch.cmake): exits 0 when this machine runs code built for
// VBL_PROBE_LEVEL, so that the default build level never exceeds what the tests can run on.
int main() {
  __builtin_cpu_init();
  return __builtin_cpu_supports(VBL_PROBE_LEVEL) ? 0 : 1;
}
