;;; Waltz line labelling, the classic OPS5 benchmark (University of Texas suite), in CLIPS 6.4.
;;; Builds edges and junctions from line facts and propagates Waltz labels. Facts come from the
;;; standard waltz*.fct files. The example's own atan2 is renamed waltz_atan2 because CLIPS 6.4
;;; has a built-in atan2 that cannot be redefined.

(deftemplate stage (slot value))
(deftemplate line (slot p1) (slot p2))
(deftemplate edge (slot p1) (slot p2) (slot joined) (slot label) (slot plotted))
(deftemplate junction (slot p1) (slot p2) (slot p3) (slot base_point) (slot type))

(deffunction waltz_atan2 (?y ?x)
   (bind ?val (atan (/ ?y ?x)))
   (if (< ?x 0) then
      (if (< ?y 0) then (bind ?val (- ?val (pi)))
       else (bind ?val (+ ?val (pi)))))
   ?val)

(deffunction get_y (?val) (mod ?val 100))
(deffunction get_x (?val) (integer (/ ?val 100)))

(deffunction get_angle (?p1 ?p2)
   (bind ?delta_x (- (get_x ?p2) (get_x ?p1)))
   (bind ?delta_y (- (get_y ?p2) (get_y ?p1)))
   (if (= ?delta_x 0) then
      (if (> ?delta_y 0) then (return (/ (pi) 2)) else (return (/ (pi) -2)))
    else
      (if (= ?delta_y 0) then
         (if (> ?delta_x 0) then (return 0.0) else (return (pi)))
       else (return (waltz_atan2 ?delta_y ?delta_x)))))

(deffunction inscribed_angle (?basepoint ?p1 ?p2)
   (bind ?angle1 (get_angle ?basepoint ?p1))
   (bind ?angle2 (get_angle ?basepoint ?p2))
   (bind ?temp (- ?angle1 ?angle2))
   (if (< ?temp 0) then (bind ?temp (- 0 ?temp)))
   (if (> ?temp (pi)) then (bind ?temp (- (* 2 (pi)) ?temp)))
   (if (< ?temp 0) then (return (- 0 ?temp)))
   ?temp)

(deffunction make-3_junction (?base_point ?p1 ?p2 ?p3)
   (bind ?angle12 (inscribed_angle ?base_point ?p1 ?p2))
   (bind ?angle13 (inscribed_angle ?base_point ?p1 ?p3))
   (bind ?angle23 (inscribed_angle ?base_point ?p2 ?p3))
   (bind ?sum1213 (+ ?angle12 ?angle13))
   (bind ?sum1223 (+ ?angle12 ?angle23))
   (bind ?sum1323 (+ ?angle13 ?angle23))
   (if (< ?sum1213 ?sum1223) then
      (if (< ?sum1213 ?sum1323) then
         (bind ?sum ?sum1213) (bind ?shaft ?p1) (bind ?barb1 ?p2) (bind ?barb2 ?p3)
       else
         (bind ?sum ?sum1323) (bind ?shaft ?p3) (bind ?barb1 ?p1) (bind ?barb2 ?p2))
    else
      (if (< ?sum1223 ?sum1323) then
         (bind ?sum ?sum1223) (bind ?shaft ?p2) (bind ?barb1 ?p1) (bind ?barb2 ?p3)
       else
         (bind ?sum ?sum1323) (bind ?shaft ?p3) (bind ?barb1 ?p1) (bind ?barb2 ?p2)))
   (bind ?delta (- ?sum (pi)))
   (if (< ?delta 0) then (bind ?delta (- 0 ?delta)))
   (if (< ?delta 0.001) then (bind ?type tee)
    else (if (> ?sum (pi)) then (bind ?type fork) else (bind ?type arrow)))
   (assert (junction (p1 (integer ?barb1)) (p2 (integer ?shaft)) (p3 (integer ?barb2))
                     (base_point ?base_point) (type ?type))))

(defrule reverse_edges
   (stage (value duplicate))
   ?f2 <- (line (p1 ?p1) (p2 ?p2))
   =>
   (assert (edge (p1 ?p1) (p2 ?p2) (joined false)))
   (assert (edge (p1 ?p2) (p2 ?p1) (joined false)))
   (retract ?f2))

(defrule done_reversing
   (declare (salience -10))
   ?f1 <- (stage (value duplicate))
   =>
   (modify ?f1 (value detect_junctions)))

(defrule make-3_junction
   (declare (salience 10))
   (stage (value detect_junctions))
   ?f2 <- (edge (p1 ?base_point) (p2 ?p1) (joined false))
   ?f3 <- (edge (p1 ?base_point) (p2 ?p2&~?p1) (joined false))
   ?f4 <- (edge (p1 ?base_point) (p2 ?p3&~?p1&~?p2) (joined false))
   =>
   (make-3_junction ?base_point ?p1 ?p2 ?p3)
   (modify ?f2 (joined true))
   (modify ?f3 (joined true))
   (modify ?f4 (joined true)))

(defrule make_L
   (stage (value detect_junctions))
   ?f2 <- (edge (p1 ?base_point) (p2 ?p2) (joined false))
   ?f3 <- (edge (p1 ?base_point) (p2 ?p3&~?p2) (joined false))
   (not (edge (p1 ?base_point) (p2 ~?p2&~?p3)))
   =>
   (assert (junction (type L) (base_point ?base_point) (p1 ?p2) (p2 ?p3)))
   (modify ?f2 (joined true))
   (modify ?f3 (joined true)))

(defrule done_detecting
   (declare (salience -10))
   ?f1 <- (stage (value detect_junctions))
   =>
   (modify ?f1 (value find_initial_boundary)))

(defrule initial_boundary_junction_L
   ?f1 <- (stage (value find_initial_boundary))
   (junction (type L) (base_point ?base_point) (p1 ?p1) (p2 ?p2))
   ?f3 <- (edge (p1 ?base_point) (p2 ?p1))
   ?f4 <- (edge (p1 ?base_point) (p2 ?p2))
   (not (junction (base_point ?bp&:(> ?bp ?base_point))))
   =>
   (modify ?f3 (label B))
   (modify ?f4 (label B))
   (modify ?f1 (value find_second_boundary)))

(defrule initial_boundary_junction_arrow
   ?f1 <- (stage (value find_initial_boundary))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   ?f3 <- (edge (p1 ?bp) (p2 ?p1))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3))
   (not (junction (base_point ?b&:(> ?b ?bp))))
   =>
   (modify ?f3 (label B))
   (modify ?f4 (label +))
   (modify ?f5 (label B))
   (modify ?f1 (value find_second_boundary)))

(defrule second_boundary_junction_L
   ?f1 <- (stage (value find_second_boundary))
   (junction (type L) (base_point ?base_point) (p1 ?p1) (p2 ?p2))
   ?f3 <- (edge (p1 ?base_point) (p2 ?p1))
   ?f4 <- (edge (p1 ?base_point) (p2 ?p2))
   (not (junction (base_point ?bp&:(< ?bp ?base_point))))
   =>
   (modify ?f3 (label B))
   (modify ?f4 (label B))
   (modify ?f1 (value labeling)))

(defrule second_boundary_junction_arrow
   ?f1 <- (stage (value find_second_boundary))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   ?f3 <- (edge (p1 ?bp) (p2 ?p1))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3))
   (not (junction (base_point ?b&:(< ?b ?bp))))
   =>
   (modify ?f3 (label B))
   (modify ?f4 (label +))
   (modify ?f5 (label B))
   (modify ?f1 (value labeling)))

(defrule match_edge
   (stage (value labeling))
   ?f2 <- (edge (p1 ?p1) (p2 ?p2) (label ?label&+|-|B))
   ?f3 <- (edge (p1 ?p2) (p2 ?p1) (label nil))
   =>
   (modify ?f2 (plotted t))
   (modify ?f3 (label ?label) (plotted t)))

(defrule label_L
   (stage (value labeling))
   (junction (type L) (base_point ?p1))
   (edge (p1 ?p1) (p2 ?p2) (label +|-))
   ?f4 <- (edge (p1 ?p1) (p2 ~?p2) (label nil))
   =>
   (modify ?f4 (label B)))

(defrule label_tee_A
   (declare (salience 5))
   (stage (value labeling))
   (junction (type tee) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   ?f3 <- (edge (p1 ?bp) (p2 ?p1) (label nil))
   ?f4 <- (edge (p1 ?bp) (p2 ?p3))
   =>
   (modify ?f3 (label B))
   (modify ?f4 (label B)))

(defrule label_tee_B
   (stage (value labeling))
   (junction (type tee) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   ?f3 <- (edge (p1 ?bp) (p2 ?p1))
   ?f4 <- (edge (p1 ?bp) (p2 ?p3) (label nil))
   =>
   (modify ?f3 (label B))
   (modify ?f4 (label B)))

(defrule label_fork-1
   (stage (value labeling))
   (junction (type fork) (base_point ?bp))
   (edge (p1 ?bp) (p2 ?p1) (label +))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2&~?p1) (label nil))
   ?f5 <- (edge (p1 ?bp) (p2 ~?p2&~?p1))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label +)))

(defrule label_fork-2
   (stage (value labeling))
   (junction (type fork) (base_point ?bp))
   (edge (p1 ?bp) (p2 ?p1) (label B))
   (edge (p1 ?bp) (p2 ?p2&~?p1) (label -))
   ?f5 <- (edge (p1 ?bp) (p2 ~?p2&~?p1) (label nil))
   =>
   (modify ?f5 (label B)))

(defrule label_fork-3
   (stage (value labeling))
   (junction (type fork) (base_point ?bp))
   (edge (p1 ?bp) (p2 ?p1) (label B))
   (edge (p1 ?bp) (p2 ?p2&~?p1) (label B))
   ?f5 <- (edge (p1 ?bp) (p2 ~?p2&~?p1) (label nil))
   =>
   (modify ?f5 (label -)))

(defrule label_fork-4
   (stage (value labeling))
   (junction (type fork) (base_point ?bp))
   (edge (p1 ?bp) (p2 ?p1) (label -))
   (edge (p1 ?bp) (p2 ?p2&~?p1) (label -))
   ?f5 <- (edge (p1 ?bp) (p2 ~?p2&~?p1) (label nil))
   =>
   (modify ?f5 (label -)))

(defrule label_arrow-1A
   (declare (salience 5))
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p1) (label ?label&B|-))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2) (label nil))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label ?label)))

(defrule label_arrow-1B
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p1) (label ?label&B|-))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3) (label nil))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label ?label)))

(defrule label_arrow-2A
   (declare (salience 5))
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p3) (label ?label&B|-))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2) (label nil))
   ?f5 <- (edge (p1 ?bp) (p2 ?p1))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label ?label)))

(defrule label_arrow-2B
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p3) (label ?label&B|-))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2))
   ?f5 <- (edge (p1 ?bp) (p2 ?p1) (label nil))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label ?label)))

(defrule label_arrow-3A
   (declare (salience 5))
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p1) (label +))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2) (label nil))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3))
   =>
   (modify ?f4 (label -))
   (modify ?f5 (label +)))

(defrule label_arrow-3B
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p1) (label +))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3) (label nil))
   =>
   (modify ?f4 (label -))
   (modify ?f5 (label +)))

(defrule label_arrow-4A
   (declare (salience 5))
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p3) (label +))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2) (label nil))
   ?f5 <- (edge (p1 ?bp) (p2 ?p1))
   =>
   (modify ?f4 (label -))
   (modify ?f5 (label +)))

(defrule label_arrow-4B
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p3) (label +))
   ?f4 <- (edge (p1 ?bp) (p2 ?p2))
   ?f5 <- (edge (p1 ?bp) (p2 ?p1) (label nil))
   =>
   (modify ?f4 (label -))
   (modify ?f5 (label +)))

(defrule label_arrow-5A
   (declare (salience 5))
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p2) (label -))
   ?f4 <- (edge (p1 ?bp) (p2 ?p1))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3) (label nil))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label +)))

(defrule label_arrow-5B
   (stage (value labeling))
   (junction (type arrow) (base_point ?bp) (p1 ?p1) (p2 ?p2) (p3 ?p3))
   (edge (p1 ?bp) (p2 ?p2) (label -))
   ?f4 <- (edge (p1 ?bp) (p2 ?p1) (label nil))
   ?f5 <- (edge (p1 ?bp) (p2 ?p3))
   =>
   (modify ?f4 (label +))
   (modify ?f5 (label +)))

(defrule done_labeling
   (declare (salience -10))
   ?f1 <- (stage (value labeling))
   =>
   (modify ?f1 (value plot_remaining_edges)))

(defrule plot_remaining
   (stage (value plot_remaining_edges))
   ?f2 <- (edge (plotted nil) (label ?label&~nil) (p1 ?p1) (p2 ?p2))
   =>
   (modify ?f2 (plotted t)))

(defrule plot_boundaries
   (stage (value plot_remaining_edges))
   ?f2 <- (edge (plotted nil) (label nil) (p1 ?p1) (p2 ?p2))
   =>
   (modify ?f2 (plotted t)))

(defrule done_plotting
   (declare (salience -10))
   ?f1 <- (stage (value plot_remaining_edges))
   =>
   (modify ?f1 (value done)))
