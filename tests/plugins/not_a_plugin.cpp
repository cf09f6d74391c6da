// Test fixture: a shared library named like a plugin (librheo_not_a_plugin.so) that exports no
// Rheo handshake; the host must refuse it by name.
extern "C" __attribute__((visibility("default"))) int rheo_fixture_unrelated_function() { return 42; }
