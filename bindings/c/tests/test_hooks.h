/* Test-only entry points of libreflex. They exist only in a library built with reflex-ffi's
 * `testing` feature (the one `make -C bindings/c test` builds into target/c-tests/lib), never
 * in the production or installed library, and are left out of include/reflex.h. */
#ifndef REFLEX_TEST_HOOKS_H
#define REFLEX_TEST_HOOKS_H

#include "reflex.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Deliberately panics inside the engine: returns REFLEX_STATUS_PANIC, and the engine then
 * refuses every later call with REFLEX_STATUS_POISONED (free it). */
enum reflex_status reflex_engine_debug_panic(struct reflex_engine *engine);

/* The same for a controller and a simulation. */
enum reflex_status reflex_controller_debug_panic(struct reflex_controller *controller);
enum reflex_status reflex_sim_debug_panic(struct reflex_sim *sim);

#ifdef __cplusplus
}
#endif

#endif /* REFLEX_TEST_HOOKS_H */
