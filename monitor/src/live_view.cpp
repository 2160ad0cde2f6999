#include "heli/monitor/live_view.hpp"

#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <cstdio>
#include <ctime>

namespace heli {

struct LiveView::Saved {
  termios keyboard;
};

LiveView::LiveView() : interactive_(isatty(STDOUT_FILENO) == 1) {
  if (!interactive_) return;
  std::fputs("\x1b[?1049h\x1b[?25l", stdout);  // alternate screen, hide the cursor
  std::fflush(stdout);
  if (isatty(STDIN_FILENO) != 1) return;
  saved_ = new Saved;
  tcgetattr(STDIN_FILENO, &saved_->keyboard);
  termios raw = saved_->keyboard;
  raw.c_lflag &= ~(ICANON | ECHO);  // keys arrive one by one and are not echoed
  raw.c_cc[VMIN] = 0;
  raw.c_cc[VTIME] = 0;
  keyboard_ = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
}

LiveView::~LiveView() {
  if (keyboard_) tcsetattr(STDIN_FILENO, TCSANOW, &saved_->keyboard);
  delete saved_;
  if (!interactive_) return;
  std::fputs("\x1b[?25h\x1b[?1049l", stdout);
  std::fflush(stdout);
}

bool LiveView::quit_requested() {
  if (!keyboard_) return false;
  pollfd p{STDIN_FILENO, POLLIN, 0};
  char c = 0;
  while (poll(&p, 1, 0) > 0 && read(STDIN_FILENO, &c, 1) == 1)
    if (c == 'q' || c == 'Q') return true;
  return false;
}

std::vector<std::string> fold(const std::string& head, const std::string& text, std::size_t width) {
  // Folds `text` after `head` at spaces so that no line is wider than `width`; the continuation
  // lines are indented like the first (or by 4 when the head leaves too little room).
  const std::size_t indent = head.size() + 20 <= width ? head.size() : 4;
  std::vector<std::string> out;
  std::string current = head;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = text.find(' ', at);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(at, end - at);
    at = end + 1;
    const bool fresh = current.size() <= indent || current == head;
    if (!fresh && current.size() + 1 + word.size() > width) {
      out.push_back(current);
      current = std::string(indent, ' ');
    }
    if (!(current.size() <= indent || current == head)) current += ' ';
    current += word;
  }
  out.push_back(current);
  return out;
}

void LiveView::draw(const std::vector<TopicRow>& rows, const LiveSummary& s) {
  int width = 200;
  winsize w{};
  if (interactive_ && ioctl(STDOUT_FILENO, TIOCGWINSZ, &w) == 0 && w.ws_col > 20) width = w.ws_col;
  std::string out;
  // Each line is cut to the terminal's width and ends by clearing the rest of the line, and the
  // whole frame is written at once from the top-left: no clear screen, so no flicker.
  auto line = [&](const std::string& text) {
    out += interactive_ && int(text.size()) > width ? text.substr(0, std::size_t(width)) : text;
    out += interactive_ ? "\x1b[K\n" : "\n";
  };
  char buf[256];
  const std::time_t now = std::time(nullptr);
  std::strftime(buf, sizeof buf, "%H:%M:%S", std::localtime(&now));
  line(std::string("heli monitor - domain ") + std::to_string(s.domain) + " - " + buf +
       (interactive_ ? "   (q quits)" : ""));
  line("");
  std::snprintf(buf, sizeof buf, "%-24s %4s %4s %9s %7s  %s", "topic", "pub", "sub", "rate", "late", "latest");
  line(buf);
  for (const TopicRow& r : rows) {
    std::snprintf(buf, sizeof buf, "%-24s %4d %4d %6.1f Hz %7ld  ", r.topic.c_str(), r.writers, r.readers, r.rate,
                  r.deadline_misses);
    for (const std::string& l : fold(buf, r.latest, std::size_t(width))) line(l);
  }
  line("");
  for (const char* legend : {"pub: matched writers   sub: readers on the domain (this monitor not counted)",
                             "rate: samples/s over the last second   late: gaps longer than the writer's deadline (the "
                             "consumer's failsafe timeout) since the start",
                             "latest: the newest sample (heli/setpoint: the set-point in force and the schedule)"})
    for (const std::string& l : fold("", legend, std::size_t(width))) line(l);
  line("");
  const auto folded = [&](const std::string& head, const std::string& text) {
    for (const std::string& l : fold(head, text, std::size_t(width))) line(l);
  };
  for (const std::string& n : s.nodes) folded("node ", n);
  if (!s.controller.empty()) folded("controller: ", s.controller);
  if (!s.estimator.empty()) folded("estimator:  ", s.estimator);
  if (!s.link.empty()) folded("link:       ", s.link);
  if (interactive_) out = "\x1b[H" + out + "\x1b[J";
  std::fwrite(out.data(), 1, out.size(), stdout);
  std::fflush(stdout);
}

}  // namespace heli
