#include "util/output_file.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "scene/scene.h"

namespace canopy {
namespace fs = std::filesystem;

namespace {

fs::path folder_of(const std::string& path) {
    fs::path parent = fs::path(path).parent_path();
    return parent.empty() ? fs::path(".") : parent;
}

}  // namespace

void check_output_path(const std::string& path, const char* what) {
    if (path.empty()) throw InputError(std::string("empty ") + what + " path");
    std::error_code ec;
    if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, not a " + what + " file");
    const fs::path folder = folder_of(path);
    if (!fs::is_directory(folder, ec))
        throw InputError(path + ": cannot write the " + what + " (folder " + folder.string() + " does not exist)");
    if (::access(folder.c_str(), W_OK | X_OK) != 0)
        throw InputError(path + ": cannot write the " + what + " (folder " + folder.string() + ": " +
                         std::strerror(errno) + ")");
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
    std::error_code ec;
    if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, not a file");
    // mkstemp: a fresh name in the target's folder, so the rename cannot cross
    // file systems and two writers never share a temporary.
    std::string tmp = (folder_of(path) / (fs::path(path).filename().string() + ".tmp-XXXXXX")).string();
    int fd = ::mkstemp(tmp.data());
    if (fd < 0) throw InputError(path + ": cannot write (" + std::strerror(errno) + ")");
    // Any failure removes the temporary (closing it first while it is open).
    auto fail = [&](const char* step) {
        const std::string reason = std::strerror(errno);
        if (fd >= 0) ::close(fd);
        ::unlink(tmp.c_str());
        throw InputError(path + ": cannot write (" + step + ": " + reason + ")");
    };
    const char* p = bytes.data();
    size_t left = bytes.size();
    while (left > 0) {
        const ssize_t n = ::write(fd, p, left);
        if (n < 0) {
            if (errno == EINTR) continue;
            fail("write");
        }
        p += n;
        left -= size_t(n);
    }
    // mkstemp makes the file 0600; give it the usual mode for new files.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    if (::fchmod(fd, 0666 & ~mask) != 0) fail("chmod");
    const int closed = ::close(fd);
    fd = -1;
    if (closed != 0) fail("close");
    if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("rename");
}

}  // namespace canopy
