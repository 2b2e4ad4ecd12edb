/* What the readers share about the files they are given. */
#define _POSIX_C_SOURCE 200809L
#include "io/io.h"

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

const char *cls__file_kind(unsigned mode)
{
    mode_t m = (mode_t)mode;
    return S_ISDIR(m)    ? " (a directory)"
           : S_ISFIFO(m) ? " (a FIFO)"
           : S_ISCHR(m) || S_ISBLK(m) ? " (a device)"
           : S_ISSOCK(m) ? " (a socket)"
                         : "";
}

cls_status cls__open_regular(const char *path, const char *what, int *fd_out,
                             long long *size)
{
    *fd_out = -1;
    /* O_NONBLOCK: open() does not wait for a FIFO's writer; the regular-file
     * check keeps reads off FIFOs and devices (/dev/zero never ends). */
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
        return cls__fail(CLS_ERROR_IO, "%s: cannot open%s%s: %s", path, what ? " " : "",
                         what ? what : "", strerror(errno));
    struct stat st;
    if (fstat(fd, &st) != 0) {
        int e = errno;
        close(fd);
        return cls__fail(CLS_ERROR_IO, "%s: cannot open: %s", path, strerror(e));
    }
    if (!S_ISREG(st.st_mode)) {
        close(fd);
        return cls__fail(CLS_ERROR_IO, "%s: not a regular file%s%s%s%s", path,
                         cls__file_kind((unsigned)st.st_mode), what ? " (a " : "",
                         what ? what : "", what ? " is one)" : "");
    }
    int fl = fcntl(fd, F_GETFL);
    if (fl == -1 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) == -1) {
        int e = errno;
        close(fd);
        return cls__fail(CLS_ERROR_IO, "%s: cannot open: %s", path, strerror(e));
    }
    *fd_out = fd;
    *size = (long long)st.st_size;
    return CLS_OK;
}
