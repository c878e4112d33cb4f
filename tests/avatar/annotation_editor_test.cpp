#include "avatar/annotation_editor.hpp"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "avatar/package.hpp"
#include "support/data.hpp"
#include "support/options.hpp"

namespace guise::avatar {
namespace {

namespace fs = std::filesystem;

constexpr float kPixelTol = 1e-3f;
const cv::Size kImage(320, 240);
const cv::Size kWindow(320, 240 + Editor::kStatusBarPx);  // the image at zoom 1

Annotation make_annotation() {
  Avatar a;
  a.name = "toon";
  a.image = cv::Mat(kImage, CV_8UC3, cv::Scalar(200, 200, 200));
  auto t = frontal_template();
  EXPECT_TRUE(t.ok());
  a.landmarks = place_template(*t, kImage);
  a.pupils = pupils_from_eyes(a.landmarks);
  a.has_pupils = true;
  return std::move(*Annotation::create(std::move(a)));
}

struct EditorTest : ::testing::Test {
  fs::path dir = guise::test::temp_dir("annotate-editor");
  Editor e{make_annotation(), EditorOptions{dir / "toon", false, 8.f}, kWindow};
  void TearDown() override { fs::remove_all(dir); }

  cv::Point2f screen_of(int i) const { return e.view().to_screen(e.annotation().point(i)); }
  void drag(cv::Point2f from, cv::Point2f to, EditorMods mods = {}) {
    e.on_mouse_move(from);
    e.on_mouse_button(EditorButton::kLeft, true, mods);
    e.on_mouse_move(0.5f * (from + to));
    e.on_mouse_move(to);
    e.on_mouse_button(EditorButton::kLeft, false, mods);
  }
};

TEST(EditorWindow, PrefersAWholeZoomThatFitsTheScreen) {
  // Small avatars at a whole zoom until the longer side reaches kMinWindowSide.
  EXPECT_EQ(Editor::preferred_window({320, 240}, {1280, 800}), cv::Size(640, 480 + Editor::kStatusBarPx));
  EXPECT_EQ(Editor::preferred_window({150, 225}, {1280, 800}), cv::Size(300, 450 + Editor::kStatusBarPx));
  EXPECT_EQ(Editor::preferred_window({700, 500}, {1280, 800}), cv::Size(700, 500 + Editor::kStatusBarPx));
  EXPECT_EQ(Editor::preferred_window({320, 240}, {400, 300}), cv::Size(320, 240 + Editor::kStatusBarPx));
  const cv::Size big = Editor::preferred_window({4000, 3000}, {1200, 822});
  EXPECT_EQ(big, cv::Size(1067, 800 + Editor::kStatusBarPx));
}

TEST(EditorWindow, FitsASmallImageToTheWindowEnlarged) {
  Editor e(make_annotation(), {}, {640, 480 + Editor::kStatusBarPx});
  EXPECT_FLOAT_EQ(e.view().zoom, 2.f);
  EXPECT_EQ(e.view().offset, cv::Point2f(0, 0));
}

TEST_F(EditorTest, FitsTheImageAndDragsAPointByTheMouseMotionOverTheZoom) {
  EXPECT_FLOAT_EQ(e.view().zoom, 1.f);
  EXPECT_EQ(e.view().offset, cv::Point2f(0, 0));
  e.on_mouse_move({100, 100});
  e.on_scroll(3, {});  // zoom in about the cursor
  const float z = e.view().zoom;
  EXPECT_NEAR(z, std::pow(Editor::kZoomStep, 3.f), kPixelTol);
  const cv::Point2f p = e.annotation().point(30);
  const cv::Point2f s = screen_of(30) + cv::Point2f(3, -2);  // within the pick radius
  e.on_mouse_move(s);
  EXPECT_EQ(e.hovered(), 30);
  drag(s, s + cv::Point2f(40, 10));
  EXPECT_EQ(e.selected(), 30);
  EXPECT_NEAR(e.annotation().point(30).x, p.x + 40 / z, kPixelTol);
  EXPECT_NEAR(e.annotation().point(30).y, p.y + 10 / z, kPixelTol);
  EXPECT_TRUE(e.annotation().dirty());
  e.on_key(EditorKey::kZ, {});
  EXPECT_NEAR(e.annotation().point(30).x, p.x, kPixelTol);
  e.on_key(EditorKey::kY, {});
  EXPECT_NEAR(e.annotation().point(30).x, p.x + 40 / z, kPixelTol);
  e.on_key(EditorKey::kZ, {true, true});  // Ctrl+Shift+Z: redo, nothing left
  EXPECT_NEAR(e.annotation().point(30).x, p.x + 40 / z, kPixelTol);
  e.on_key(EditorKey::kZ, {false, true});  // Ctrl+Z: undo
  EXPECT_NEAR(e.annotation().point(30).x, p.x, kPixelTol);
}

TEST_F(EditorTest, ShiftDragMovesTheGroup) {
  const Landmarks before = e.annotation().avatar().landmarks;
  drag(screen_of(50), screen_of(50) + cv::Point2f(0, 16), {true, false});
  for (int i = 0; i < 68; ++i) {
    EXPECT_NEAR(e.annotation().point(i).y, before(i, 1) + (i >= 48 ? 16.f : 0.f), kPixelTol) << i;
  }
}

TEST_F(EditorTest, DraggingElsewherePansAndScrollingZoomsAboutTheCursor) {
  const Landmarks before = e.annotation().avatar().landmarks;
  const cv::Point2f offset = e.view().offset;
  drag({5, 5}, {25, 15});
  EXPECT_TRUE(e.annotation().avatar().landmarks == before);
  EXPECT_NEAR(e.view().offset.x, offset.x + 20, kPixelTol);
  EXPECT_NEAR(e.view().offset.y, offset.y + 10, kPixelTol);
  const cv::Point2f cursor(100, 100);
  e.on_mouse_move(cursor);
  const cv::Point2f under = e.view().to_image(cursor);
  e.on_scroll(1, {});
  EXPECT_NEAR(e.view().zoom, Editor::kZoomStep, kPixelTol);
  EXPECT_NEAR(e.view().to_image(cursor).x, under.x, kPixelTol);
  EXPECT_NEAR(e.view().to_image(cursor).y, under.y, kPixelTol);
  e.on_key(EditorKey::kF, {});
  EXPECT_FLOAT_EQ(e.view().zoom, 1.f);
  EXPECT_EQ(e.view().offset, cv::Point2f(0, 0));
}

TEST_F(EditorTest, RightClickSetsThePupilAndTheWheelOverItSetsItsRadius) {
  const cv::Point2f target = e.annotation().point(44) + cv::Point2f(0.5f, 0.25f);
  e.on_mouse_move(e.view().to_screen(target));
  e.on_mouse_button(EditorButton::kRight, true, {});
  e.on_mouse_button(EditorButton::kRight, false, {});
  EXPECT_NEAR(e.annotation().pupil(1).centre.x, target.x, kPixelTol);
  EXPECT_NEAR(e.annotation().pupil(1).centre.y, target.y, kPixelTol);
  const float r = e.annotation().pupil(1).radius;
  const float zoom = e.view().zoom;
  e.on_scroll(2, {});
  EXPECT_NEAR(e.annotation().pupil(1).radius, r * Editor::kRadiusStep * Editor::kRadiusStep, kPixelTol);
  EXPECT_FLOAT_EQ(e.view().zoom, zoom);
  e.on_scroll(1, {false, true});  // Ctrl: zoom even over a pupil
  EXPECT_NEAR(e.view().zoom, zoom * Editor::kZoomStep, kPixelTol);
}

TEST_F(EditorTest, ArrowKeysNudgeTheSelectedPoint) {
  e.on_key(EditorKey::kRight, {});
  EXPECT_FALSE(e.annotation().dirty());  // nothing selected yet
  e.on_key(EditorKey::kTab, {});
  e.on_key(EditorKey::kTab, {});
  ASSERT_EQ(e.selected(), 1);
  const cv::Point2f p = e.annotation().point(1);
  e.on_key(EditorKey::kRight, {});
  e.on_key(EditorKey::kDown, {false, true});  // Ctrl: 10 px
  EXPECT_NEAR(e.annotation().point(1).x, p.x + Editor::kNudgePx, kPixelTol);
  EXPECT_NEAR(e.annotation().point(1).y, p.y + Editor::kNudgeLargePx, kPixelTol);
  e.on_key(EditorKey::kTab, {true, false});
  EXPECT_EQ(e.selected(), 0);
}

TEST_F(EditorTest, SavesWithSAndLoadsBack) {
  drag(screen_of(8), screen_of(8) + cv::Point2f(0, -6));
  e.on_key(EditorKey::kS, {});
  EXPECT_FALSE(e.annotation().dirty());
  auto loaded = load_package(dir / "toon");
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  EXPECT_TRUE(loaded->landmarks.isApprox(e.annotation().avatar().landmarks, 1e-6f));
  const auto msgs = e.take_messages();
  ASSERT_FALSE(msgs.empty());
  EXPECT_NE(msgs.back().find("saved " + (dir / "toon").string()), std::string::npos) << msgs.back();
  EXPECT_TRUE(e.take_messages().empty());
}

TEST_F(EditorTest, SaveFailuresAreReportedAndChangeNothing) {
  fs::create_directories(dir / "toon");
  drag(screen_of(8), screen_of(8) + cv::Point2f(0, -6));
  e.on_key(EditorKey::kS, {});
  EXPECT_TRUE(e.annotation().dirty());
  EXPECT_TRUE(fs::is_empty(dir / "toon"));
  const auto msgs = e.take_messages();
  ASSERT_FALSE(msgs.empty());
  EXPECT_NE(msgs.back().find("already exists"), std::string::npos) << msgs.back();
}

TEST_F(EditorTest, QuitsAtOnceWhenSavedAndOnlyOnASecondQWithUnsavedChanges) {
  drag(screen_of(8), screen_of(8) + cv::Point2f(0, -6));
  e.on_key(EditorKey::kQ, {});
  EXPECT_FALSE(e.quit_requested());
  auto msgs = e.take_messages();
  ASSERT_FALSE(msgs.empty());
  EXPECT_NE(msgs.back().find("unsaved changes"), std::string::npos);
  e.on_key(EditorKey::kH, {});  // anything else disarms
  e.on_key(EditorKey::kEscape, {});
  EXPECT_FALSE(e.quit_requested());
  e.on_close_request();  // the window's close button counts as a second q
  EXPECT_TRUE(e.quit_requested());
}

TEST_F(EditorTest, QuitsAtOnceWithoutChanges) {
  e.on_key(EditorKey::kQ, {});
  EXPECT_TRUE(e.quit_requested());
}

TEST_F(EditorTest, HelpListsTheBindingsInTheTerminal) {
  e.on_key(EditorKey::kH, {});
  EXPECT_TRUE(e.help_shown());
  EXPECT_EQ(e.take_messages().size(), Editor::key_help().size());
}

TEST_F(EditorTest, RendersTheImagePointsAndPupilsWhereTheViewPutsThem) {
  cv::Mat pic = e.render();
  ASSERT_EQ(pic.size(), kWindow);
  ASSERT_EQ(pic.type(), CV_8UC3);
  // A landmark's screen position shows its group colour (nose: green) ...
  const cv::Point2f s = screen_of(30);
  const cv::Vec3b nose = pic.at<cv::Vec3b>(static_cast<int>(s.y), static_cast<int>(s.x));
  EXPECT_GT(nose[1], 150);
  EXPECT_LT(nose[2], 150);
  // ... the image elsewhere (the grey of the test image), and a red ring on the pupil circle
  // (zoomed in, so that the eye's points are apart from it).
  EXPECT_EQ(pic.at<cv::Vec3b>(5, 5), cv::Vec3b(200, 200, 200));
  const Pupil& p = e.annotation().pupil(0);
  e.on_mouse_move(e.view().to_screen(p.centre));
  e.on_scroll(4, {false, true});
  e.on_mouse_move({1, 1});  // no hover label
  pic = e.render();
  const cv::Point2f ring = e.view().to_screen(p.centre + cv::Point2f(p.radius, 0));
  bool red = false;
  for (int dx = -1; dx <= 1; ++dx) {
    const cv::Vec3b c = pic.at<cv::Vec3b>(static_cast<int>(ring.y), static_cast<int>(ring.x) + dx);
    red = red || (c[2] > 200 && c[1] < 150);
  }
  EXPECT_TRUE(red);
  // The status line: darker than the image.
  EXPECT_LT(pic.at<cv::Vec3b>(kWindow.height - 2, kWindow.width - 2)[0], 50);
}

TEST_F(EditorTest, KStepsThroughTheKeyframesAndXRemovesOne) {
  e.on_key(EditorKey::kK, {});
  EXPECT_EQ(e.annotation().layer(), "anger");
  e.on_key(EditorKey::kK, {true, false});
  EXPECT_EQ(e.annotation().layer(), "");
  e.on_key(EditorKey::kK, {true, false});  // backwards wraps round to the last
  EXPECT_EQ(e.annotation().layer(), "surprise");
  // No pupils are drawn on a keyframe (they belong to the neutral face): zoomed in, where
  // the neutral face shows the pupil's red ring apart from the eye's points.
  const Pupil& p = e.annotation().pupil(0);
  e.on_mouse_move(e.view().to_screen(p.centre));
  e.on_scroll(4, {false, true});
  e.on_mouse_move({1, 1});
  auto red_ring = [&] {
    const cv::Mat pic = e.render();
    const cv::Point2f ring = e.view().to_screen(p.centre + cv::Point2f(p.radius, 0));
    bool red = false;
    for (int dx = -1; dx <= 1; ++dx) {
      const cv::Vec3b c = pic.at<cv::Vec3b>(static_cast<int>(ring.y), static_cast<int>(ring.x) + dx);
      red = red || (c[2] > 200 && c[1] < 150);
    }
    return red;
  };
  EXPECT_FALSE(red_ring());
  e.on_key(EditorKey::kK, {});  // forwards wraps round to the neutral face
  ASSERT_EQ(e.annotation().layer(), "");
  EXPECT_TRUE(red_ring());
  e.on_key(EditorKey::kK, {true, false});
  ASSERT_EQ(e.annotation().layer(), "surprise");
  e.on_key(EditorKey::kF, {});

  // Grey pixels of the image area (the test image is 200 grey; points and lines are
  // coloured): the neutral points drawn beneath a keyframe's are grey rings.
  auto grey_pixels = [&] {
    e.on_mouse_move({1, 1});  // no hover label
    const cv::Mat pic = e.render();
    int n = 0;
    for (int y = 0; y < kImage.height; ++y) {
      for (int x = 0; x < kImage.width; ++x) {
        const cv::Vec3b c = pic.at<cv::Vec3b>(y, x);
        n += c[0] >= 130 && c[0] <= 185 && std::abs(c[0] - c[1]) < 8 && std::abs(c[1] - c[2]) < 8;
      }
    }
    return n;
  };
  const int unmoved = grey_pixels();
  const cv::Point2f brow = screen_of(24);
  drag(brow, brow + cv::Point2f(0, -8), {true, false});  // the whole left brow up
  EXPECT_TRUE(e.annotation().layer_exists());
  EXPECT_NEAR(e.annotation().point(24).y, e.annotation().neutral_point(24).y - 8, kPixelTol);
  EXPECT_NEAR(e.annotation().point(22).y, e.annotation().neutral_point(22).y - 8, kPixelTol);
  const int moved = grey_pixels();
  EXPECT_GE(moved, unmoved + 20) << "the brow's five neutral points show as grey rings";
  // The avatar's own keyframes come first now: surprise is next after the neutral face.
  ASSERT_TRUE(e.on_key(EditorKey::kK, {true, false}));  // back to the neutral face: no rings
  EXPECT_EQ(e.annotation().layer(), "");
  EXPECT_LT(grey_pixels(), 5);
  e.on_key(EditorKey::kK, {});
  ASSERT_EQ(e.annotation().layer(), "surprise");

  // Right-click does not move a pupil here, and says why.
  e.on_mouse_move(screen_of(37));
  const cv::Point2f before = e.annotation().pupil(0).centre;
  e.on_mouse_button(EditorButton::kRight, true, {});
  EXPECT_EQ(e.annotation().pupil(0).centre, before);
  e.on_key(EditorKey::kX, {});
  EXPECT_FALSE(e.annotation().layer_exists());
  EXPECT_TRUE(e.annotation().avatar().keyframes.empty());
  e.on_key(EditorKey::kZ, {});
  ASSERT_EQ(e.annotation().avatar().keyframes.size(), 1u);

  // s saves it; the package loads with the keyframe.
  e.on_key(EditorKey::kS, {});
  auto loaded = load_package(dir / "toon");
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  ASSERT_EQ(loaded->keyframes.size(), 1u);
  EXPECT_EQ(loaded->keyframes[0].name, "surprise");
}

TEST(EditorOptions, ATargetAndAPositivePickRadiusAreNeeded) {
  EditorOptions ok;
  ok.target = "/tmp/avatar";
  ASSERT_TRUE(ok.validate().ok());
  guise::test::expect_refused(ok, [](EditorOptions& o) { o.target.clear(); }, "target");
  guise::test::expect_refused(ok, [](EditorOptions& o) { o.pick_radius_px = 0; }, "pick_radius_px");
}

}  // namespace
}  // namespace guise::avatar
