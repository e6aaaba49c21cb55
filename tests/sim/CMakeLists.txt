# ORB for the feature-count test; the door-sign reader (vision) for the legibility test.
target_link_libraries(test_sim PRIVATE opencv_features2d wayfinder::vision)
target_link_libraries(test_sim PRIVATE wayfinder::slam)  # crowd adaptation test
