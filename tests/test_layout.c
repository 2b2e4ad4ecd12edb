/* The device's layout of every struct the host passes to a kernel by value
 * (kernels/cls_shared.h, CLS_SHARED_STRUCTS and CLS_SHARED_FIELDS) against
 * the host's sizeof and offsetof: the probe kernel (kernels/probe.cl) reports
 * what the OpenCL compiler made of the same header. */
#include "testutil.h"
#include "device/device.h"

#include <stddef.h>
#include <stdio.h>
#include <string.h>

enum {
#define COUNT_ONE(...) +1
    N_STRUCTS = 0 CLS_SHARED_STRUCTS(COUNT_ONE),
    N_FIELDS = 0 CLS_SHARED_FIELDS(COUNT_ONE),
#undef COUNT_ONE
};

typedef struct entry {
    const char *type, *what;
    int host;
} entry;

static size_t host_layout(entry *e)
{
    size_t i = 0;
#define HOST_SIZE(T) e[i++] = (entry){#T, "sizeof(" #T ")", (int)sizeof(T)};
    CLS_SHARED_STRUCTS(HOST_SIZE)
#undef HOST_SIZE
#define HOST_FIELD(T, f) e[i++] = (entry){#T, "offsetof(" #T ", " #f ")", (int)offsetof(T, f)};
    CLS_SHARED_FIELDS(HOST_FIELD)
#undef HOST_FIELD
    return i;
}

static void test_device_struct_layout_matches_host(void **state)
{
    entry e[N_STRUCTS + N_FIELDS];
    size_t n = host_layout(e);
    assert_int_equal(n, N_STRUCTS + N_FIELDS);
    int dev[N_STRUCTS + N_FIELDS + 1];
    int count = 0;
    tu_assert_ok(cls__struct_layout_device(tu_context(), dev, (int)(sizeof dev / sizeof dev[0]),
                                           &count));
    assert_int_equal(count, (int)n);
    int bad = 0;
    for (size_t i = 0; i < n; ++i)
        if (dev[i] != e[i].host) {
            print_error("%s: device %d, host %d\n", e[i].what, dev[i], e[i].host);
            ++bad;
        }
    if (bad)
        fail_msg("%d of %zu layout entries differ between device and host", bad, n);
}

/* The field list covers every byte: each struct's fields, in order, sit at
 * 0, 4, 8, ... up to its size (they are all 4-byte scalars), so a field added
 * to a struct but not to CLS_SHARED_FIELDS is noticed. */
static void test_field_list_covers_each_struct(void **state)
{
    entry e[N_STRUCTS + N_FIELDS];
    host_layout(e);
    size_t seen = 0;
    for (size_t s = 0; s < N_STRUCTS; ++s) {
        int expect = 0;
        for (size_t f = N_STRUCTS; f < N_STRUCTS + N_FIELDS; ++f) {
            if (strcmp(e[f].type, e[s].type) != 0)
                continue;
            if (e[f].host != expect)
                fail_msg("%s is %d, expected %d (a field missing from CLS_SHARED_FIELDS?)",
                         e[f].what, e[f].host, expect);
            expect += 4;
            ++seen;
        }
        if (expect != e[s].host)
            fail_msg("%s is %d, but its listed fields cover %d bytes", e[s].what, e[s].host,
                     expect);
    }
    assert_int_equal(seen, N_FIELDS);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_device_struct_layout_matches_host),
        cmocka_unit_test(test_field_list_covers_each_struct),
    };
    return cmocka_run_group_tests(tests, NULL, tu_teardown);
}
