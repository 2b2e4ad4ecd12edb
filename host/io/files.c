/* What the readers share about the files they are given. */
#include "io/io.h"

#include <sys/stat.h>

const char *cls__file_kind(unsigned mode)
{
    mode_t m = (mode_t)mode;
    return S_ISDIR(m)    ? " (a directory)"
           : S_ISFIFO(m) ? " (a FIFO)"
           : S_ISCHR(m) || S_ISBLK(m) ? " (a device)"
           : S_ISSOCK(m) ? " (a socket)"
                         : "";
}
