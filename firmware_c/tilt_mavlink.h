/*
 * tilt_mavlink.h — the one place the firmware includes pymavlink's generated C (build/.../tiltctl).
 *
 * The generated headers are third-party code we do not edit. Under -Wall -Wextra -Werror gcc warns in
 * them about taking the address of packed members (mavlink_message_t's payload is accessed through
 * casts; the access is byte-safe on both targets: x86-64 and Cortex-M4 allow unaligned word loads
 * and mavlink copies floats with memcpy) and, in some versions, about casts that change alignment.
 * Under the stricter set of STYLE.md (-pedantic -Wconversion ...) they also warn about implicit
 * conversions. Those warnings are switched off here only, with push/pop, so our own code keeps
 * every warning (tilt_fw.c and the boards also build clean with -pedantic -Wconversion
 * -Wdouble-promotion -Wfloat-equal -Wswitch-enum).
 */
#ifndef TILT_MAVLINK_H_INCLUDED
#define TILT_MAVLINK_H_INCLUDED

/* No quaternion/Euler helpers: they pull in libm (sinf, atan2f), which the firmware never uses. */
#ifndef MAVLINK_NO_CONVERSION_HELPERS
#define MAVLINK_NO_CONVERSION_HELPERS
#endif

/* One link: keep mavlink's static per-channel state small. */
#ifndef MAVLINK_COMM_NUM_BUFFERS
#define MAVLINK_COMM_NUM_BUFFERS 1
#endif

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpragmas"
#pragma GCC diagnostic ignored "-Waddress-of-packed-member"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wfloat-conversion"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#endif

#include "tiltctl/mavlink.h"

#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#endif /* TILT_MAVLINK_H_INCLUDED */
