/* The device's layout of the structs the host passes by value: sizeof each
 * (CLS_SHARED_STRUCTS order), then the offset of each field
 * (CLS_SHARED_FIELDS order), as ints. A driver that pads or aligns a field
 * differently from the host would read garbage silently; tests/test_layout.c
 * compares this with the host's offsetof, as Cycles tests its kernel structs. */
#ifndef CLS_EMBEDDED
#include "cls_shared.h"
#endif

__kernel void struct_layout(__global int *out)
{
    if (get_global_id(0) != 0)
        return;
    int i = 0;
#define CLS_PROBE_SIZE(T) out[i++] = (int)sizeof(T);
    CLS_SHARED_STRUCTS(CLS_PROBE_SIZE)
#undef CLS_PROBE_SIZE
#define CLS_PROBE_FIELD(T, f)                                                       \
    {                                                                             \
        T v;                                                                      \
        out[i++] = (int)((__private char *)&v.f - (__private char *)&v);          \
    }
    CLS_SHARED_FIELDS(CLS_PROBE_FIELD)
#undef CLS_PROBE_FIELD
}
