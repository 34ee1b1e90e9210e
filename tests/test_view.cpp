// canopy view on a virtual X display (Xvfb, started here) with lavapipe, the
// validation layer on (--validate: any message fails the command with exit
// 4): its screenshot equals the headless render of the same camera and size;
// the heat maps of two structures differ while their shaded images agree;
// key presses sent to the window switch the structure; without a display
// the command says so and exits 2.
#include <poll.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "cli_support.h"
#include "trace/backend.h"

// After GoogleTest: Xlib's macros (None, Bool, Status) would break its headers.
#include <X11/Xlib.h>
#include <X11/Xutil.h>
#include <X11/keysym.h>

namespace {

using namespace cli_test;
namespace fs = std::filesystem;

// One Xvfb per test process (ctest runs each test in its own, several at
// once), on a display number the server picks itself (-displayfd): choosing
// a free number here raced with a concurrent test's Xvfb, whose server this
// process then used until that test ended and took it away. -noreset: by
// default the server resets when its last client leaves (this process's
// probe, each viewer run), and a viewer connecting during the reset was
// refused ("Failed to open display"; 1 run in about 15 under ctest -j4).
class XvfbDisplay {
public:
    static XvfbDisplay& get() {
        static XvfbDisplay d;
        return d;
    }
    bool ok() const { return pid_ > 0; }
    const std::string& name() const { return name_; }
    const std::string& why() const { return why_; }
    // What a failed viewer's report adds: whether the server still runs, its
    // socket is there and this process can still connect.
    std::string health() const {
        int status = 0;
        const bool alive = pid_ > 0 && ::waitpid(pid_, &status, WNOHANG) == 0;
        const std::string socket = "/tmp/.X11-unix/X" + name_.substr(1);
        Display* d = XOpenDisplay(name_.c_str());
        if (d) XCloseDisplay(d);
        return "[Xvfb on " + name_ + ": " + (alive ? "running" : "gone") + ", " + socket +
               (fs::exists(socket) ? " present" : " missing") + ", " + (d ? "this test connects" : "this test cannot connect") +
               "]\n";
    }
    ~XvfbDisplay() {
        if (pid_ > 0) {
            ::kill(pid_, SIGTERM);
            int status = 0;
            ::waitpid(pid_, &status, 0);
        }
    }

private:
    pid_t pid_ = -1;
    std::string name_, why_;
    XvfbDisplay() {
        const char* xvfb = "/usr/bin/Xvfb";
        if (!fs::exists(xvfb)) {
            why_ = "Xvfb is not installed (Debian: xvfb; tools/setup.sh test installs it)";
            return;
        }
        int fds[2];
        if (::pipe(fds) != 0) {
            why_ = "could not make a pipe for Xvfb's display number";
            return;
        }
        std::vector<std::string> args = {xvfb, "-displayfd", std::to_string(fds[1]), "-screen", "0", "1280x1024x24", "-noreset",
                                         "-nolisten", "tcp"};
        std::vector<char*> argv;
        for (std::string& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        posix_spawn_file_actions_t fa;
        posix_spawn_file_actions_init(&fa);
        posix_spawn_file_actions_addclose(&fa, fds[0]);
        posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
        posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
        if (posix_spawn(&pid_, xvfb, &fa, nullptr, argv.data(), environ) != 0) pid_ = -1;
        posix_spawn_file_actions_destroy(&fa);
        ::close(fds[1]);
        // The server writes its display number and a newline once it listens
        // (or closes the pipe and exits if it cannot start); up to 10 s.
        std::string number;
        for (int waited = 0; pid_ > 0 && waited < 100;) {
            pollfd p{fds[0], POLLIN, 0};
            if (::poll(&p, 1, 100) <= 0) {
                ++waited;
                continue;
            }
            char c = 0;
            if (::read(fds[0], &c, 1) != 1 || c == '\n') break;
            number += c;
        }
        ::close(fds[0]);
        if (pid_ > 0 && !number.empty()) {
            name_ = ":" + number;
            if (Display* d = XOpenDisplay(name_.c_str())) {
                XCloseDisplay(d);
                return;
            }
        }
        if (pid_ > 0) {
            ::kill(pid_, SIGKILL);
            ::waitpid(pid_, nullptr, 0);
            pid_ = -1;
        }
        why_ = "could not start Xvfb";
    }
};

class View : public Cli {
protected:
    void SetUp() override {
        Cli::SetUp();
        if (!XvfbDisplay::get().ok()) GTEST_SKIP() << XvfbDisplay::get().why();
    }
    // The display, and (under the asan preset) no leak report from the viewer
    // itself: lavapipe's window-system code keeps allocations in globals of
    // its own module, which the Vulkan loader unloads at vkDestroyInstance, so
    // LeakSanitizer reports them from an unknown module that no suppression
    // can name (preloading libvulkan_lvp.so makes the report go away).
    // Address and undefined-behaviour errors still fail the viewer.
    std::vector<std::string> display_env() const {
        const char* asan = std::getenv("ASAN_OPTIONS");
        return {"DISPLAY=" + XvfbDisplay::get().name(), "WAYLAND_DISPLAY=",
                std::string("ASAN_OPTIONS=") + (asan ? std::string(asan) + ":" : "") + "detect_leaks=0"};
    }
    Result view(std::vector<std::string> args, int timeout_s = 120) {
        args.insert(args.begin(), "view");
        args.push_back("--validate");
        Result r = run(args, timeout_s, display_env());
        if (r.code != 0) r.err += XvfbDisplay::get().health();
        return r;
    }
};

// Fewer than 0.1% of pixels differ by more than 1/255.
void expect_same_image(const canopy::Image& a, const canopy::Image& b, const std::string& what) {
    ASSERT_EQ(a.width, b.width) << what;
    ASSERT_EQ(a.height, b.height) << what;
    const size_t differ = canopy::test::differing_pixels(a, b, 1);
    EXPECT_LE(double(differ), 1e-3 * double(a.pixels.size())) << what << ": " << differ << " pixels differ";
}

TEST_F(View, ScreenshotEqualsTheHeadlessRender) {
    for (const std::string& name : {canopy::default_structure().name, std::string(canopy::kEmbreeName)}) {
        const char* accel = name.c_str();
        SCOPED_TRACE(accel);
        const Result v = view({"--width", "320", "--height", "240", "--frames", "3", "--accel", accel, "--screenshot",
                               path("view.png")});
        ASSERT_EQ(v.code, 0) << v;
        EXPECT_NE(v.out.find("wrote"), std::string::npos) << v;
        const Result r = run({"render", "--width", "320", "--height", "240", "--accel", accel, "--out", path("render.png")});
        ASSERT_EQ(r.code, 0) << r;
        const canopy::Image shot = canopy::read_png(path("view.png")), image = canopy::read_png(path("render.png"));
        expect_same_image(shot, image, std::string("view against render, ") + accel);
        // Not a blank window: the scene is there (the image has more than two colours).
        std::set<uint32_t> colours(shot.pixels.begin(), shot.pixels.end());
        EXPECT_GT(colours.size(), 100u);
    }
}

TEST_F(View, HeatMapsOfTwoStructuresDifferWhileTheirShadedImagesAgree) {
    // 640 x 480: the pixels where two structures' hits differ (silhouettes and
    // the room's corners, rays within rounding of an edge) grow with the
    // image's width, the image with its area.
    // One structure of each kernel family (a BVH and the grid).
    const std::vector<const canopy::StructureType*> two = canopy::test::one_per_family();
    ASSERT_GE(two.size(), 2u);
    const std::string a = two[0]->name, b = two[1]->name;
    std::map<std::string, canopy::Image> shaded, heat;
    for (const std::string& name : {a, b}) {
        const char* accel = name.c_str();
        for (const char* mode : {"shaded", "heat"}) {
            const std::string file = path(std::string(accel) + "_" + mode + ".png");
            const Result v = view({"--width", "640", "--height", "480", "--frames", "2", "--accel", accel, "--mode", mode,
                                   "--screenshot", file});
            ASSERT_EQ(v.code, 0) << v;
            (std::string(mode) == "shaded" ? shaded : heat)[accel] = canopy::read_png(file);
        }
    }
    expect_same_image(shaded[a], shaded[b], "shaded " + a + " against shaded " + b);
    const size_t differ = canopy::test::differing_pixels(heat[a], heat[b], 8);
    EXPECT_GT(double(differ), 0.2 * double(heat[a].pixels.size()))
        << "the heat maps of " << a << " and " << b << " should differ (" << two[0]->work_unit << " against "
        << two[1]->work_unit << " visited)";
    // And a heat map is not the shaded image.
    EXPECT_GT(canopy::test::differing_pixels(heat[a], shaded[a], 8), heat[a].pixels.size() / 2);
}

TEST_F(View, BoxesViewDrawsTheStructureOverTheImage) {
    const Result shaded = view({"--width", "256", "--height", "192", "--frames", "2", "--screenshot", path("s.png")});
    ASSERT_EQ(shaded.code, 0) << shaded;
    for (const canopy::StructureType* type : canopy::structures()) {
        const char* accel = type->name.c_str();
        const Result boxes = view({"--width", "256", "--height", "192", "--frames", "2", "--mode", "boxes", "--accel",
                                   accel, "--screenshot", path("b.png")});
        ASSERT_EQ(boxes.code, 0) << boxes;
        const size_t differ = canopy::test::differing_pixels(canopy::read_png(path("b.png")), canopy::read_png(path("s.png")), 8);
        EXPECT_GT(differ, 500u) << accel << ": no box edges drawn";
    }
}

// X errors (a window gone between the search and the event) are counted, not
// fatal: Xlib's default handler would end the test process.
int g_x_errors = 0;
int count_x_error(Display*, XErrorEvent*) {
    ++g_x_errors;
    return 0;
}

// The window titled "canopy" on `d`, or 0.
Window find_window(Display* d, Window w) {
    char* name = nullptr;
    if (XFetchName(d, w, &name) && name) {
        const bool match = std::string(name) == "canopy";
        XFree(name);
        if (match) return w;
    }
    Window root, parent, *children = nullptr;
    unsigned n = 0;
    if (!XQueryTree(d, w, &root, &parent, &children, &n)) return 0;
    Window found = 0;
    for (unsigned i = 0; i < n && !found; ++i) found = find_window(d, children[i]);
    if (children) XFree(children);
    return found;
}

void send_key(Display* d, Window w, KeySym sym) {
    for (int type : {KeyPress, KeyRelease}) {
        XKeyEvent e{};
        e.type = type;
        e.display = d;
        e.window = w;
        e.root = DefaultRootWindow(d);
        e.subwindow = None;
        e.time = CurrentTime;
        e.same_screen = True;
        e.keycode = XKeysymToKeycode(d, sym);
        e.state = 0;
        XSendEvent(d, w, True, type == KeyPress ? KeyPressMask : KeyReleaseMask, reinterpret_cast<XEvent*>(&e));
        XFlush(d);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
}

TEST_F(View, KeyPressesSentToTheWindowSwitchTheStructure) {
    // The viewer runs until Escape; its stdout goes to a file we watch.
    const std::string out = path("view_stdout"), err = path("view_stderr");
    const pid_t pid =
        spawn_program({CANOPY_BINARY, "view", "--width", "200", "--height", "150", "--validate"}, out, err, display_env());
    ASSERT_GT(pid, 0);
    struct Reap {
        pid_t pid;
        ~Reap() {
            if (pid > 0 && ::waitpid(pid, nullptr, WNOHANG) == 0) {
                ::kill(pid, SIGKILL);
                ::waitpid(pid, nullptr, 0);
            }
        }
    } reap{pid};

    auto wait_for = [&](const std::string& text, int seconds) {
        for (int i = 0; i < seconds * 10; ++i) {
            if (slurp(out).find(text) != std::string::npos) return true;
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
        return false;
    };
    ASSERT_TRUE(wait_for("built " + canopy::default_structure().name, 60)) << slurp(out) << slurp(err);
    XSetErrorHandler(count_x_error);
    Display* d = XOpenDisplay(XvfbDisplay::get().name().c_str());
    ASSERT_NE(d, nullptr);
    Window w = 0;
    for (int i = 0; i < 100 && !w; ++i) {
        w = find_window(d, DefaultRootWindow(d));
        if (!w) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_NE(w, 0u) << "no window titled canopy";
    // The cycle: every registered structure, then Embree. Tab from the first
    // (the default) to the second, the last number key to Embree, 1 back to
    // the first.
    const std::vector<canopy::Backend> cycle = canopy::backends();
    ASSERT_GE(cycle.size(), 3u);
    ASSERT_LE(cycle.size(), 9u);
    const std::string first = cycle[0].name(), second = cycle[1].name();
    send_key(d, w, XK_Tab);
    EXPECT_TRUE(wait_for("structure: " + first + " -> " + second, 30)) << slurp(out);
    EXPECT_TRUE(wait_for("built " + second, 60)) << slurp(out);
    send_key(d, w, KeySym(XK_1 + (cycle.size() - 1)));
    EXPECT_TRUE(wait_for("structure: " + second + " -> embree", 30)) << slurp(out);
    send_key(d, w, XK_1);
    EXPECT_TRUE(wait_for("structure: embree -> " + first, 30)) << slurp(out);
    send_key(d, w, XK_m);  // shaded -> heat
    EXPECT_TRUE(wait_for("mode: shaded -> heat-nodes", 30)) << slurp(out);
    send_key(d, w, XK_Escape);
    XCloseDisplay(d);
    int status = -1;
    for (int i = 0; i < 300; ++i) {
        if (::waitpid(pid, &status, WNOHANG) == pid) {
            reap.pid = -1;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_EQ(reap.pid, -1) << "the viewer did not close on Escape";
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << slurp(out) << slurp(err);
}

TEST_F(Cli, ViewWithoutADisplaySaysSoAndExits2) {
    const Result r = run({"view", "--frames", "1"}, 60, {"DISPLAY=", "WAYLAND_DISPLAY="});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_NE(r.err.find("display"), std::string::npos) << r;
    EXPECT_EQ(count_lines(r.err), 1) << r;
}

TEST_F(Cli, ViewScreenshotNeedsFrames) {
    const Result r = run({"view", "--screenshot", "x.png"}, 60, {"DISPLAY=", "WAYLAND_DISPLAY="});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_NE(r.err.find("--frames"), std::string::npos) << r;
}

}  // namespace
